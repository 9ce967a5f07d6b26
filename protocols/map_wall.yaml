# Hand-eye terrain map (paper 001, Sec. 2, Fig. 2 and 5): the camera on the tip of the limb looks at
# the terrain from several poses; the depth frames are overlaid into one map by the end-effector
# pose from forward kinematics, and handholds are detected on the map (paper 000's pipeline). One
# view of a steep hold cannot see its far flank, so those fingers' contacts would be guesses; views
# from the left, the right and below see every flank (docs/contracts.md §4.7, tests/test_terrain_map.py).
# Each trial stores the view frames (with intrinsics and pose sidecars), a poses file and the map;
# `labrun detect samples/trialNNNN_map.npy` re-runs the detection on a stored map.
name: map_wall
title: Hand-eye terrain map of a steep hold, and the handholds detected on it
citation: "Uno et al.: Terrain Sensing and Gripping State Determination by a Hand-Eye Camera of a Climbing Robot for Lunar Skylight Exploration"

procedure:
  kind: map
  # Camera poses, world frame (docs/contracts.md §3: x right along the wall, y up, z out of the wall towards
  # the robot): where the camera is (eye_mm) and the point its optical axis goes through (target_mm).
  # Here: 420 mm out from the wall, 200 mm to the left, to the right and below the hold at the origin.
  views:
    - {eye_mm: [-200, 0, 420], target_mm: [0, 0, 0]}     # from the left
    - {eye_mm: [200, 0, 420], target_mm: [0, 0, 0]}      # from the right
    - {eye_mm: [0, -200, 420], target_mm: [0, 0, 0]}     # from below
  cell_mm: 1.0                     # map cells of 1 mm: finer than the camera's pixel pitch at 0.47 m
  bounds_mm: [-150, 150, -150, 150]   # x_min, x_max, y_min, y_max: the hold and some wall around it
  scene: cone75                    # simulated rig only: the 110 mm, 75° cone; a real camera sees the real wall

# Nothing is varied: the map is built again, so the two repetitions show how repeatable it is.
repetitions: 2

on_error: pause

instructions:
  setup: >-
    Mount the hold at the world origin of the wall and the hand-eye camera on the limb. If the limb
    cannot move the camera by itself, you will be asked to place it at each view in turn.
  trial: >-
    Check that nothing has moved and that the wall is evenly lit, then confirm to start the views.
