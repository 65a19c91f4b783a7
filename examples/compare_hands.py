"""The design-space axis "hand": one knife grasp, four hands (healthy, index amputated at the DIP,
thumb range of motion halved, a 10-year-old's hand).

Every variant holds the knife with the SAME grasp (``grasp_like``, the library side of
``grav-design grasp --like grasp.json --hand H``): the wrist pose and joint angles are kept and
only what lost contact (or now penetrates) is changed, so the comparison shows the hand, not
a re-fitted grasp. Each change is printed.

Run:  python examples/compare_hands.py [OUT_DIR] [--step 5]
Prints per-finger reach volumes and overlaps against the healthy hand and writes a bar chart
OUT_DIR/hands.png (default OUT_DIR: ./compare_hands).
"""

import argparse
import warnings
from pathlib import Path

from grav_design.analysis.compare import compare, volume_chart
from grav_design.grasp.auto import grasp_from_template, grasp_like
from grav_design.hand.names import DOFS, FINGER_DOFS
from grav_design.hand.presets import get_hand
from grav_design.hand.variants import amputate, limit_rom
from grav_design.objects import get_object
from grav_design.simulate import SimulationWarning, simulate

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("out", nargs="?", type=Path, default=Path("compare_hands"), help="output folder")
ap.add_argument("--step", type=float, default=5.0, help="joint lattice step, degrees")
args = ap.parse_args()
out = args.out
knife = get_object("knife")
healthy = get_hand("adult-male-50")
grasp = grasp_from_template(healthy, knife, "index_finger_extension")

# thumb range of motion halved: every thumb limit moves halfway towards the grasp angle
thumb_half = healthy
for i, dof in enumerate(DOFS[FINGER_DOFS["thumb"]]):
    a = min(max(grasp.angles[i], healthy.rom_min[i]), healthy.rom_max[i])
    joint, axis = dof.split(":")
    thumb_half = limit_rom(thumb_half, joint, axis, a + (healthy.rom_min[i] - a) / 2, a + (healthy.rom_max[i] - a) / 2)
amputated = amputate(healthy, "index", "DIP")
# the same grasp on every adult hand; the simulator says when it widens a locked or narrowed
# range to include the grasp angle (the amputated DIP): expected here, so not shown
warnings.simplefilter("ignore", SimulationWarning)
grasps = {
    "healthy": grasp,
    "index amputated at DIP": grasp_like(grasp, amputated),
    "thumb RoM halved": grasp_like(grasp, thumb_half),
    "child-10": grasp_like(grasp, get_hand("child-10")),
}
for name, g in list(grasps.items())[1:]:
    for change in g.placement["changes"]:
        print(f"{name}: {change}")

gravs = [simulate(g, fingers=["thumb", "index"], step_deg=args.step, elements=("pad", "nail")) for g in grasps.values()]
result = compare(gravs, objects=[knife] * len(gravs), names=list(grasps))
for c in result["comparisons"]:
    print(f"{c['b']}  (differs in: {', '.join(c['axes'])})")
    for r in c["fingers"]:
        print(
            f"  {r['finger']:6s} volume {r['volume_a_cm3']:6.1f} -> {r['volume_b_cm3']:6.1f} cm3, Jaccard {r['jaccard']:.2f}, "
            f"reachable only by the healthy hand {r['only_a_cm3']:6.1f} cm3, haptic {r['haptic_area_delta_mm2']:+7.1f} mm2"
        )
    for n in c["notes"]:
        print(f"  note: {n}")
out.mkdir(parents=True, exist_ok=True)
volume_chart(result, out / "hands.png", title="Knife, index finger extension: reach per finger")
print(f"chart: {out / 'hands.png'}")
