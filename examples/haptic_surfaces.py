"""Where can the fingertips touch the knife while holding it? (opportunistic haptic surfaces)

Run:  python examples/haptic_surfaces.py [OUT_DIR] [--step 5]
Writes the analysis (meshes + JSON) to OUT_DIR (default: ./knife_haptics) and prints the patches.
"""

import argparse

from grav_design.analysis.analyze import analyze
from grav_design.grasp.auto import grasp_from_template
from grav_design.hand.presets import get_hand
from grav_design.objects import get_object
from grav_design.simulate import simulate

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("out", nargs="?", default="knife_haptics", help="output folder")
ap.add_argument("--step", type=float, default=5.0, help="joint lattice step, degrees")
args = ap.parse_args()
out = args.out
knife = get_object("knife")
grasp = grasp_from_template(get_hand("adult-male-50"), knife, "index_finger_extension")
grav = simulate(grasp, step_deg=args.step, elements=("pad", "nail"))

# the blade is no place for a button: forbid it (its faces and 2 mm around them)
result = analyze(grav, knife, tolerance_mm=1.5, blockers=["forbid:faces:blade:2"])
free = analyze(grav, knife, tolerance_mm=1.5)
print(
    f"haptic area with the blade allowed: {free.haptics.area_mm2():.0f} mm2; blade forbidden: {result.haptics.area_mm2():.0f} mm2"
)
for p in free.haptics.patches:
    print(
        f"  patch {p.id}: {p.finger:6s} {p.element:4s} {p.area_mm2:7.1f} mm2 at {p.centroid_mm.round(1)} mm, "
        f"cost min {p.cost_min_deg:.0f} deg, median {p.cost_median_deg:.0f} deg"
    )
summary = free.write(out)
print(f"wrote {len(summary['files'])} files to {out}/")
