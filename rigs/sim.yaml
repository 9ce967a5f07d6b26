# The simulated bench: every role is played by suregrip.sim, so any protocol runs on a laptop with no
# hardware (`labrun protocols/pull_cone.yaml` uses this file when neither --rig, LABRUN_RIG nor the
# protocol's `rig:` names another). Runs made here are marked `simulated: true` in their manifest.
#
# A real bench is a copy of this file with real drivers in the roles it has, for example
#   camera: {driver: realsense, serial: "..."}          # D435i, instead of the rendered scene
#   gauge:  {driver: mark10, port: /dev/ttyUSB0}        # or imada / modbus
#   servo:  {driver: dynamixel, port: /dev/ttyUSB1, id: 1}
#   camera_pose: {position_mm: [310, 400, 450], rotation: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]}
# (those drivers arrive with their own fields; `labrun schema` lists what the installed version accepts).
# Replaying recorded frames instead of a live camera:
#   camera: {driver: playback, files: [recordings/wall.db3]}   # paths relative to this file
name: sim
description: Everything simulated (scene renderer with D435i noise, force model, limb model).

# Gripper definition, relative to this file: the 10-finger PSG of paper 000.
gripper: psg10.yaml

camera:
  driver: sim
  distance_mm: 450.0   # camera to wall for scenes that place the camera themselves (Fig. 5 set-up)
  noise: true          # D435i depth noise, stereo shadows and speckle; false gives the clean render

# No camera_pose: simulated scenes know where their camera is. A real bench measures it (world frame
# of docs/contracts.md §3: x right along the wall, y up, z out of the wall) so detect trials report world mm.

gauge:
  driver: sim
  noise_N: 0.03        # reading noise, newtons RMS (a Mark-10 M5-10 is good to about 0.01 N)
  scatter: 0.08        # trial-to-trial scatter of the peak force, as a share of its mean

servo:
  driver: sim          # opens and closes the gripper

limb:
  driver: sim
  lag_s: 0.1           # a free limb follows its command with this first-order lag
  compliance_mm: 0.3   # how far a hooked gripper lets the limb move (grip-state trials)
  vo_noise_mm: 0.05    # visual-odometry position noise per frame

operator:
  driver: console      # prompts and confirmations on the terminal

pace_s: 0.0            # wall-clock seconds per simulated trial; raise it to watch a demo run
