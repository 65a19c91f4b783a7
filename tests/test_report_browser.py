"""The HTML report in a real headless browser (Chromium): it loads offline with no console
messages from the page, and its 3-D scene draws (the screenshot holds the point cloud).

Chromium comes from the distribution's packages (``apt-get install chromium``;
scripts/setup-and-test.sh installs it when it is missing); without it these tests skip.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)")

#: Console lines the browser itself writes for any WebGL page under software rendering;
#: they are performance notices of the GL driver, not messages of the page.
BROWSER_NOTICES = (
    re.compile(r"GL Driver Message \(OpenGL, Performance"),
    re.compile(r"^Canvas2D: Multiple readback operations using getImageData"),
)


def load_in_chromium(page: Path, screenshot: Path, size=(1280, 2000), budget_ms: int = 20000):
    """Open ``page`` offline in headless Chromium (every host name fails to resolve).

    Returns
    -------
    messages : list of str
        The page's console output (every console.* call and uncaught error), without the
        browser's own GL performance notices.
    image : (h, w, 3) uint8
        A screenshot of the page after ``budget_ms`` of virtual time.
    """
    from PIL import Image

    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--enable-logging=stderr",
        "--v=0",
        "--no-proxy-server",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--hide-scrollbars",
        "--no-first-run",
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={screenshot}",
        page.resolve().as_uri(),
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert screenshot.is_file(), run.stderr[-2000:]
    messages = []
    for line in run.stderr.splitlines():
        m = re.search(r':CONSOLE(?::|\()\d+\)?\] "(.*)", source: (.*)$', line)
        if m and not any(p.search(m.group(1)) for p in BROWSER_NOTICES):
            messages.append(f"{m.group(1)} ({m.group(2)})")
        elif "net::ERR" in line or "Failed to load resource" in line:
            messages.append(line)
    with Image.open(screenshot) as im:
        return messages, np.asarray(im.convert("RGB"))


def cloud_pixels(image: np.ndarray) -> int:
    """Pixels in cost-ramp colours (green..yellow..red) away from the page's left and right
    edges: the WebGL point cloud (plotly's colour bar sits at the right edge, the legend
    swatches at the left)."""
    w = image.shape[1]
    a = image[:, int(0.1 * w) : int(0.85 * w)].astype(int)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return int(((b < 90) & (np.maximum(r, g) > 170) & ((g - b) > 110)).sum())


HOSTILE = [
    "</script><script>console.log('PWNED')</script>",
    "<img src=x onerror=\"console.log('pwned')\">",
    "\"quote' & <b>bold</b>",
    "ünïcødé ✓ 指",
    "{{constructor.constructor('console.log(1)')()}}",
]


@needs_chromium
def test_report_with_hostile_widget_names_loads_cleanly(tmp_path):
    from grav_design.viz import report
    from tests.test_viz_render import hand_grav

    layout = {
        "widgets": [
            {
                "name": n,
                "finger": "index",
                "position_mm": [10.0 * k, -95, 40],
                "normal": [0, -1, 0],
                "cost_deg": 10.0 + k,
            }
            for k, n in enumerate(HOSTILE)
        ]
    }
    out = report(hand_grav(2000), layout=layout, out=tmp_path / "hostile.html", title="<script>x</script> report")
    page = out.read_text(encoding="utf-8")
    # outside the JSON data blocks no name is markup: tables, headings and titles escape it
    markup = re.sub(r'<script type="application/json"[^>]*>.*?</script>', "", page, flags=re.S)
    markup = re.sub(r"<script>.*?</script>", "", markup, flags=re.S)
    assert "PWNED" not in markup.replace("console.log(&#x27;PWNED&#x27;)", "")
    assert "<img src=x" not in markup and "<b>bold" not in markup and "<script>x" not in markup
    messages, shot = load_in_chromium(out, tmp_path / "hostile.png", size=(1280, 1100))
    assert messages == []
    assert cloud_pixels(shot) > 3000


@needs_chromium
def test_a_report_without_webgl_points_is_caught(tmp_path):
    """The check can fail: a page with the plotly scene but no points has no cloud pixels."""
    from grav_design.grav import GraV
    from grav_design.viz import report

    g = GraV(
        np.zeros((0, 3)),
        np.zeros(0),
        np.zeros(0, int),
        np.zeros(0, np.int8),
        np.zeros((0, 21), np.float32),
        metadata={"object": {"name": "nothing"}},
    )
    out = report(g, obj=False, hand=False, out=tmp_path / "empty.html")
    messages, shot = load_in_chromium(out, tmp_path / "empty.png", size=(1280, 1100), budget_ms=8000)
    assert cloud_pixels(shot) < 500
