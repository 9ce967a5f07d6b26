# Slope detection on the 60° truncated cone (paper 000, Sec. V-C, Table IV): the contacts and slopes
# that the depth image gives on each section plane of the gripper, against the cone's CAD values.
# The planes follow from the gripper (ten fingers 36° apart give five planes, docs/contracts.md §5), not
# from the 45° the text mentions.
name: slope_cone60
title: Contact positions and slopes on the five section planes of the 60° cone (Table IV)
citation: "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"

procedure:
  kind: slope
  frames: 5
  # The cone of the grasping tests; its CAD contacts for the PSG-10 are u = ±53.9 mm, v = 40.94 mm.
  cone:
    base_diameter_mm: 135.0
    height_mm: 61.0
    incline_deg: 60.0

# No factors: one cone, one camera distance. Each repetition re-seats the cone, so the spread also
# shows how much the result depends on where the cone sits in the image.
repetitions: 4

on_error: pause

instructions:
  setup: >-
    Mount the 60° cone (height 61 mm, base diameter 135 mm) on the wall and place the D435i square
    to the wall in front of it, as for the detection test.
  trial: >-
    Re-seat the cone in its mount, step out of view and confirm to capture.
