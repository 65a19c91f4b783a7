"""Analysis timings and step dependence: knife, index finger extension, thumb + index, pad + nail.

Run:  python bench/bench_analysis.py
Prints, per step: points, reach fields, motion boundaries, haptic patches, free-hand simulation +
object boundary (seconds), and the index/thumb occupied vs reach volumes (cm3).
"""

import time

from grav_design.analysis.blockers import keep_out_for
from grav_design.analysis.boundaries import free_hand_reach, motion_boundaries, object_boundaries, refine_mesh
from grav_design.analysis.haptics import haptic_surfaces
from grav_design.analysis.reach import compute_reach
from grav_design.grasp.auto import grasp_from_template
from grav_design.hand.presets import get_hand
from grav_design.objects import get_object
from grav_design.simulate import simulate


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


knife = get_object("knife")
grasp = grasp_from_template(get_hand("adult-male-50"), knife, "index_finger_extension")
simulate(grasp, fingers=["index"], step_deg=15.0)  # compile the simulator first
rows = []
for step in (5.0, 2.5):
    grav, t_sim = timed(lambda: simulate(grasp, step_deg=step, elements=("pad", "nail")))
    keep = keep_out_for([], knife)
    reach, t_reach = timed(lambda: compute_reach(grav, keep_out=keep))
    _, t_mb = timed(lambda: motion_boundaries(grav, reach=reach))
    refined = refine_mesh(knife.mesh, 0.002)
    _, t_hap = timed(lambda: haptic_surfaces(grav, knife, refined=refined))
    free, t_free = timed(lambda: free_hand_reach(grav))
    _, t_ob = timed(lambda: object_boundaries(free, knife.mesh, refined=refined))
    f = reach.fingers
    rows.append(
        (
            step,
            len(grav),
            t_sim,
            t_reach,
            t_mb,
            t_hap,
            t_free,
            t_ob,
            f["index"].occupied.volume_cm3,
            f["index"].field.volume_cm3,
            f["thumb"].occupied.volume_cm3,
            f["thumb"].field.volume_cm3,
        )
    )

head = (
    "step deg",
    "points",
    "sim s",
    "reach s",
    "motion s",
    "haptic s",
    "free sim s",
    "obj bnd s",
    "index occ cm3",
    "index vol cm3",
    "thumb occ cm3",
    "thumb vol cm3",
)
print(" | ".join(head))
for r in rows:
    print(" | ".join(f"{v:.2f}" if isinstance(v, float) else str(v) for v in r))
