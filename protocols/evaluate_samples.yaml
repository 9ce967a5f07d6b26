# Algorithm evaluation (paper 000, Sec. IV-D and V-D, Fig. 8): rate three samples from depth alone
# (GR, f_u and the verdict GR >= 0.4 and f_u >= 2), then pull the gripper off each at 0° to check
# the verdict against the force it actually holds.
name: evaluate_samples
title: Suitability of a cone, a climbing hold and a rock, predicted and pulled (Fig. 8)
citation: "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"

procedure:
  kind: evaluate
  frames: 3                  # depth frames per rating
  samples:
    - name: cone50
      description: "50° truncated cone"
    - name: pu_hold
      description: "polyurethane climbing hold"
    - name: limestone
      description: "limestone rock"
  # The check pull after each rating; the same pull settings as the grasping tests.
  pull:
    kind: pull
    timeout_s: 30
    sample_rate_hz: 100
    detach_drop_fraction: 0.5
    min_peak_N: 0.2

factors:
  sample: [cone50, pu_hold, limestone]

# "Tests were performed at a 0° pulling direction, where F_p is expected to be minimal."
fixed:
  pull_angle_deg: 0

repetitions: 3               # 3 samples x 3 = 9 trials

# Swapping samples means unbolting one and bolting another: block by sample, shuffle nothing else.
order:
  kind: blocked
  by: sample
  seed: 3

on_error: pause

instructions:
  setup: >-
    Fit all ten fingers; finger f1 sits 18° above horizontal and f1..f5 are the upper fingers.
    Zero the force gauge. Place the D435i square to the sample mount.
  trial: >-
    Step out of the camera's view and confirm to capture {sample}; when asked, seat and close the
    gripper on it and pull at {pull_angle_deg}° until it detaches.
  on_change:
    sample: >-
      Change the sample: bolt {sample} to the mount with its grasping face towards the camera.
