"""Script a UI layout from a widget list: simulate a grasp, place the widgets inside its GraV.

Run:  python examples/layout_from_widgets.py [WIDGETS] [--object knife] [--grasp index_finger_extension]
          [--step 5] [--min-spacing 15] [--out layout_out]

WIDGETS is a widget file (JSON or YAML, see docs/layout.md; default: examples/widgets_cooking.json,
the workshop's next / back / recipe / video). Writes OUT/layout.json (object frame, mm), a PNG of
the layout and the GraV, and prints one line per placed widget.
"""

import argparse
from pathlib import Path

from grav_design.grasp import grasp_from_template
from grav_design.hand import get_hand
from grav_design.layout import load_widgets, optimize_layout
from grav_design.objects import get_object
from grav_design.simulate import simulate
from grav_design.viz import render

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("widgets", nargs="?", default=Path(__file__).with_name("widgets_cooking.json"), type=Path)
ap.add_argument("--object", default="knife", help="built-in object name or mesh path")
ap.add_argument("--grasp", default="index_finger_extension", help="grasp template (Feix name)")
ap.add_argument("--step", type=float, default=5.0, help="joint lattice step, degrees")
ap.add_argument("--min-spacing", type=float, default=15.0, help="gap between widget edges, mm")
ap.add_argument("--out", type=Path, default=Path("layout_out"), help="output folder")
args = ap.parse_args()

widgets = load_widgets(args.widgets)
obj = get_object(args.object)
grasp = grasp_from_template(get_hand("adult-male-50"), obj, args.grasp)
grav = simulate(grasp, step_deg=args.step)
layout = optimize_layout(grav, widgets, mesh=obj.mesh, min_spacing_mm=args.min_spacing)

args.out.mkdir(parents=True, exist_ok=True)
layout.save(args.out / "layout.json")
render(grav, obj=obj, hand=grasp, layout=layout.to_dict(), view="iso", out=args.out / "layout.png")
print(
    f"{len(layout.widgets)} widgets on the {', '.join(grasp.free_fingers)} in the {args.grasp} grasp of the {obj.name}"
    f" ({'proven optimal' if layout.optimal else 'best found'}, {layout.seconds:.1f} s):"
)
for w in layout.widgets:
    x, y, z = w.position_mm
    print(
        f"  {w.name:10s} {w.finger:6s} at ({x:6.1f}, {y:6.1f}, {z:6.1f}) mm, cost {w.cost_deg:5.1f} deg, "
        f"{w.to_nearest_widget_mm or 0:5.1f} mm to the nearest widget"
    )
print(f"wrote {args.out / 'layout.json'} and {args.out / 'layout.png'}")
