# Batch spec for examples/batch_ycb.py: every YCB scan x every built-in grasp template.
# The script replaces `objects` with "<the YCB folder given on its command line>/*.ply";
# run it by hand with:  grav-design batch examples/batch_ycb.yaml --out ycb_gravs
# after pointing `objects` at your copy of the scans.
objects:
  - ycb/*.ply            # relative to this file's folder
grasps:
  - all                  # every built-in template; one that cannot hold an object is a recorded failure
hands:
  - adult-male-50
step_deg: 15             # coarse lattice: the whole YCB set finishes in minutes on 2 cores
backend: fast
elements: [centre]
