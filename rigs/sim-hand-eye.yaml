# The simulated bench with a hand-eye camera on the limb: it renders colour and depth of a textured
# hold wall from wherever the limb really is, so grip-state trials can be judged by the built-in
# visual odometry (protocol `odometry: camera`) rather than by the simulated limb's noise model.
# About 60 ms a frame (render + odometry): a 5 s move at 30 Hz takes ~9 s a trial.
name: sim-hand-eye
description: Simulated bench; the camera rides on the limb (colour + depth, for visual odometry).
gripper: psg10.yaml

camera:
  driver: sim
  hand_eye: true
  hand_eye_distance_mm: 300.0   # camera to wall, as on a climbing robot's forearm
  noise: true                   # D435i depth errors

limb:
  driver: sim
  lag_s: 0.1
  compliance_mm: 0.3
