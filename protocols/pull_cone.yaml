# Grasping test on the truncated cone (paper 000, Sec. IV-A, Table I): the pull-off force F_p of the
# 10-finger gripper by surface incline and pull angle. Table I is what `labrun report` rebuilds from
# this protocol's runs, and theta_s,min is chosen from its 0° column.
name: pull_cone
title: Pull-off force on a sandpaper cone by surface incline and pull angle (Table I)
citation: "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"

procedure:
  kind: pull
  timeout_s: 30              # a pull that has not detached after 30 s is stopped and marked failed
  sample_rate_hz: 100        # gauge readings per second; the peak of a slow hand pull needs no more
  detach_drop_fraction: 0.5  # detached once the force falls below half of the peak so far
  min_peak_N: 0.2            # a peak below this means the gripper never held (trial fails)

# Full factorial: 3 cone inclines x 4 pull angles ("0° to 90° in 30° increments").
factors:
  surface_incline_deg: [50, 60, 70]
  pull_angle_deg: [0, 30, 60, 90]

# Constant columns of every trial: the cone with all ten fingers fitted.
fixed:
  surface: cone
  fingers: "1-10"            # quoted: a finger set is text (canonical form, see suregrip/protocol/fingers.py)

repetitions: 4               # "Each pulling configuration was tested four times": 3 x 4 x 4 = 48 trials

# Changing the cone means unclamping and re-clamping it; changing the pull angle only moves the gauge.
# Blocking by incline swaps the cone three times instead of after almost every trial, while the
# shuffled order inside each block keeps drift in the spines or the sandpaper from lining up with
# the pull angle.
order:
  kind: blocked
  by: surface_incline_deg
  seed: 1                    # fixed shuffle, so a repeated run meets the trials in the same order

on_error: pause              # a gauge hiccup asks the operator (retry / skip / abort) instead of losing the run

instructions:
  setup: >-
    Cover each truncated cone (height 61 mm, base diameter 135 mm) with #40 sandpaper and fit all
    ten fingers (1-10) to the gripper. Zero the force gauge with nothing attached. Pull by hand,
    slowly and steadily, along the set angle until the gripper comes off.
  trial: >-
    Seat the open gripper centred on the {surface_incline_deg}° cone with finger f1 18° above
    horizontal, close it, set the pull line to {pull_angle_deg}°, then confirm and pull until it
    detaches.
  on_change:
    surface_incline_deg: >-
      Change the cone: clamp the {surface_incline_deg}° cone in the fixture and check that its
      sandpaper is not worn smooth.

# Inputs of the threshold derivation (Sec. V-A): XCLIMBER, 5.5 kg under lunar gravity on three
# supporting limbs needs F_p,min = 5.5 x 1.62 / 3 = 3 N per gripper.
analysis:
  robot_mass_kg: 5.5
  gravity_m_s2: 1.62
  supporting_limbs: 3
  safety_factor: 2.5         # the lab's margin over F_p,min (the paper's choice, 60°, gives 3.9 x)
