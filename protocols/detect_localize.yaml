# Handhold detection and localisation (paper 000, Sec. IV-B and V-B, Fig. 5 and 7, Table III): the
# depth camera looks at a wall with four climbing holds whose positions were measured by hand; each
# trial finds the holds in the depth image and compares their world positions with those.
# Table III's printed distances are not recomputed from its printed coordinates (docs/contracts.md §5): the
# report computes errors from the data, as 3-D distances and as differences of ranges.
name: detect_localize
title: Detection and localisation of four handholds on a wall (Table III)
citation: "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"

procedure:
  kind: detect
  frames: 5                  # depth frames captured per trial
  match_within_mm: 40.0      # a detection is paired with a measured hold only within this distance
  # Ground truth of Table III, world frame (docs/contracts.md §3: x right along the wall, y up, z out of it).
  handholds:
    - {id: 1, position_mm: [220, 480, 61]}
    - {id: 2, position_mm: [400, 480, 61]}
    - {id: 3, position_mm: [220, 325, 61]}
    - {id: 4, position_mm: [400, 325, 61]}

# Nothing is varied: the same wall is captured again in every repetition, so the spread between
# repetitions is the sensor's repeatability.
repetitions: 3

on_error: pause

instructions:
  setup: >-
    Mount the four handholds at the measured positions and place the D435i square to the wall at
    its initial position (Fig. 5). Measure the camera pose in the world frame and enter it as
    camera_pose in the rig file. Keep people and tools out of the camera's view.
  trial: >-
    Check that nothing has moved and the wall is evenly lit, then confirm to capture.
