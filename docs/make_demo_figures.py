"""Make the user guide's pictures (docs/img/demo-*.png) from a real run of the demo (rerunnable).

    python docs/make_demo_figures.py [--work build/demo] [--out docs/img] [--reuse]

Runs ``grav_design.demo.run_demo`` into ``--work`` (``--reuse`` keeps an earlier run whose
summary.json says it worked), then copies the chosen PNGs of the demo into ``--out`` (the
knife with its layout, the injured hand's layout, the knife's analysis, the comparison chart),
puts the fork and the pitcher side by side, and shrinks any picture above 300 KB. Prints one
line per picture with its size.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

MAX_BYTES = 300_000

#: picture in docs/img -> PNG of the demo folder
COPIES = {
    "demo-knife.png": "knife.png",
    "demo-knife-injured.png": "knife-injured.png",
    "demo-compare.png": "knife-compare.png",
}


def _png_bytes(image) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def _write_small(image, dest: Path) -> int:
    """Write ``image`` as PNG, shrunk by 0.8 per round until it is below MAX_BYTES; returns bytes."""
    from PIL import Image

    from grav_design.io.atomic import atomic_write_bytes

    data = _png_bytes(image)
    while len(data) > MAX_BYTES and image.width > 200:
        image = image.resize((int(image.width * 0.8), int(image.height * 0.8)), Image.LANCZOS)
        data = _png_bytes(image)
    atomic_write_bytes(dest, data)
    return len(data)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=REPO / "build" / "demo", help="folder of the demo run")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "img", help="folder for the pictures")
    ap.add_argument("--reuse", action="store_true", help="reuse an earlier successful demo run in --work")
    args = ap.parse_args(argv)

    from PIL import Image

    from grav_design.demo import run_demo

    summary_path = args.work / "summary.json"
    if args.reuse and summary_path.is_file() and json.loads(summary_path.read_text()).get("ok"):
        summary = json.loads(summary_path.read_text())
        print(f"reusing the demo run in {args.work}")
    else:
        t = time.perf_counter()
        summary = run_demo(args.work)
        print(f"demo run in {time.perf_counter() - t:.1f} s -> {args.work}")
    if not summary["ok"]:
        print("the knife scenario failed: " + next(r["reason"] for r in summary["scenarios"] if r["name"] == "knife"))
        return 1
    for p in summary["problems"]:
        print(f"note: {p['step']}: {p['reason']}")
    args.out.mkdir(parents=True, exist_ok=True)

    made: dict[str, int] = {}
    for dest, src in COPIES.items():
        if (args.work / src).is_file():
            made[dest] = _write_small(Image.open(args.work / src).convert("RGB"), args.out / dest)

    # the knife's analysis: motion boundary (outline), object boundary, haptic patches
    if (args.work / "knife-analysis.png").is_file():
        made["demo-knife-analysis.png"] = _write_small(
            Image.open(args.work / "knife-analysis.png").convert("RGB"), args.out / "demo-knife-analysis.png"
        )

    # the object axis of the design space: the fork and the pitcher side by side
    pair = [args.work / f"{n}.png" for n in ("fork", "pitcher") if (args.work / f"{n}.png").is_file()]
    if pair:
        ims = [Image.open(p).convert("RGB") for p in pair]
        h = min(im.height for im in ims)
        ims = [im.resize((int(im.width * h / im.height), h), Image.LANCZOS) for im in ims]
        canvas = Image.new("RGB", (sum(im.width for im in ims), h), "white")
        x = 0
        for im in ims:
            canvas.paste(im, (x, 0))
            x += im.width
        canvas = canvas.resize((canvas.width // 2, canvas.height // 2), Image.LANCZOS)
        made["demo-objects.png"] = _write_small(canvas, args.out / "demo-objects.png")

    for name, size in made.items():
        print(f"{name:28s} {size / 1024:6.0f} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
