# The handhold bench: a live D435i looking square at the wall (paper 000, Fig. 5), everything else
# simulated. `labrun rig check rigs/bench-realsense.yaml` prints the camera's intrinsics and the share
# of valid depth pixels; `labrun record rigs/bench-realsense.yaml wall.db3 --frames 30` films the wall.
name: bench-realsense
description: Live RealSense D435i; other roles simulated.
gripper: psg10.yaml

camera:
  driver: realsense
  serial: null                        # the first camera found; give the serial when two are plugged in
  width: 640
  height: 480
  fps: 30
  color: false

# Measured camera-to-world pose (docs/contracts.md §3): 450 mm from the wall, square to it.
camera_pose:
  position_mm: [310, 400, 450]
  rotation: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
