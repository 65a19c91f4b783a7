"""The HTML report with hostile names in every string it shows (issue 12): the page's own
scripts stay intact, every embedded JSON block holds no raw '<', '>' or '&', and every text
reaches the page escaped (and the data round-trips to the very same strings)."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import trimesh

from grav_design.objects.types import GraspObject
from grav_design.viz import report
from grav_design.viz.embed import json_for_html
from tests.test_viz_render import _write_analysis, hand_grav

HOSTILE = [
    "<!--<script>",
    "</script><script>alert(1)</script>",
    "a&amp;b <b>x</b>",
    "[bold]x[/bold] [/x]",
    "\u2028line\u2029",
    "'\"><img src=x onerror=alert(1)>",
    "]]><!-- -->",
]


def _layout() -> dict:
    return {
        "widgets": [
            {
                "name": name,
                "finger": "index",
                "position_mm": [10 + 5 * i, -95, 40],
                "normal": [0, -1, 0],
                "cost_deg": 14.5,
                "to_boundary_mm": 6.25,
                "to_nearest_widget_mm": 31.0,
                "to_rest_mm": 12.0,
            }
            for i, name in enumerate(HOSTILE)
        ],
        "method": HOSTILE[1],
        "status": HOSTILE[2],
    }


class _Scripts(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.scripts: list[tuple[dict, str]] = []
        self._open: dict | None = None
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "script":
            self._open = dict(attrs)
            self.scripts.append((self._open, ""))

    def handle_data(self, data):
        if self._open is not None:
            attrs, text = self.scripts[-1]
            self.scripts[-1] = (attrs, text + data)

    def handle_endtag(self, tag):
        if tag == "script":
            self._open = None


def test_json_for_html_escapes_exactly_the_dangerous_characters():
    data = {"k<>&": HOSTILE, "n": [1.5, None, True]}
    text = json_for_html(data)
    assert not set("<>&\u2028\u2029") & set(text)
    assert json.loads(text) == data
    assert json_for_html(json.dumps(data)) == text  # an already serialised JSON string gives the same


def test_report_with_hostile_names_everywhere(tmp_path):
    g = hand_grav(60)
    g.metadata["object"]["name"] = HOSTILE[0]
    g.metadata["hand"]["name"] = HOSTILE[1]
    g.metadata["created_utc"] = HOSTILE[2]
    g.metadata["step_deg"] = 5.0
    mesh = trimesh.creation.box(extents=(0.02, 0.03, 0.1))
    obj = GraspObject(
        name=HOSTILE[3],
        mesh=mesh,
        frames={},
        content_hash="x",
        watertight=True,
        source=HOSTILE[6],
        units_in="m",
        face_groups={},
        description=HOSTILE[5],
    )

    out = report(
        g,
        obj=obj,
        layout=_layout(),
        analysis=_write_analysis(tmp_path / "an"),
        out=tmp_path / "r.html",
        title=HOSTILE[4],
    )
    page = out.read_text(encoding="utf-8")
    parser = _Scripts()
    parser.feed(page)
    kinds = [a.get("type") or "js" for a, _ in parser.scripts]
    # the same scripts as a benign report: plotly, the two JSON blocks, the page's own code
    assert kinds.count("application/json") == 2 and kinds.count("js") == 2, kinds
    assert parser.tags.count("img") == 0  # nothing hostile became an element
    for attrs, text in parser.scripts:
        if attrs.get("type") == "application/json":
            assert not set("<>&\u2028\u2029") & set(text), attrs
            json.loads(text)
    data = json.loads(next(t for a, t in parser.scripts if a.get("id") == "grav-data"))
    figure = json.loads(next(t for a, t in parser.scripts if a.get("id") == "grav-figure"))
    blob = json.dumps(data, ensure_ascii=False) + json.dumps(figure, ensure_ascii=False)
    # every widget name reaches the data intact (escaped only for the HTML parser)
    names = [w.get("widget") for w in data["widgets"]]
    assert names == HOSTILE, names
    assert HOSTILE[3] in blob  # the object's name
    # outside the scripts, no hostile text is left raw
    outside = re.sub(r"<script\b[^>]*>.*?</script>", "", page, flags=re.S)
    for bad in ("<!--<script>", "<img", "</script><script>", "<b>x</b>"):
        assert bad not in outside
