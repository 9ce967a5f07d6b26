# Finger-combination test (paper 000, Sec. IV-A and V-A, Table II): the pull-off force on the 60°
# cone with only some fingers fitted, to show that the number of upper-half fingers (f1..f5 for a
# downward pull) matters as much as the total. Table II's n_f, n_u and GR follow from each set.
name: finger_combinations
title: Pull-off force on the 60° cone for eleven finger combinations (Table II)
citation: "Panorel, Goh, Nagaoka: SureGrip: Perceptual Grasping of Natural Handholds for Free-Climbing Robots"

procedure:
  kind: pull
  timeout_s: 30
  sample_rate_hz: 100
  detach_drop_fraction: 0.5
  min_peak_N: 0.2

# Table II's combinations FC1..FC11, in the canonical spelling of suregrip/protocol/fingers.py: one
# run of five or more consecutive fingers is written first-last, anything else is a comma list. Quoted,
# because a finger set is text. They are listed in the order the blocks run (see `order` below), a
# fixed scramble of the table's order (numpy default_rng(2).permutation(11) + 1 = FC3, FC1, FC10,
# FC8, FC11, FC6, FC7, FC4, FC5, FC9, FC2), so that spine and sandpaper wear over the run does not
# climb with n_f as it would in the table's order. Table II itself sorts by n_f and n_u.
factors:
  fingers:
    - "2,3,4,5"              # FC3:  n_f 4, n_u 4
    - "2,3,4"                # FC1:  n_f 3, n_u 3
    - "1,2,5,6,7,8,9,10"     # FC10: n_f 8, n_u 3
    - "1,2,4,5,6,10"         # FC8:  n_f 6, n_u 4
    - "1-10"                 # FC11: all ten
    - "1-5"                  # FC6:  n_f 5, n_u 5 (the upper half only)
    - "1,6,7,8,9,10"         # FC7:  n_f 6, n_u 1
    - "6-10"                 # FC4:  n_f 5, n_u 0 (the lower half only)
    - "1,2,4,5,6"            # FC5:  n_f 5, n_u 4
    - "1,5,6,7,8,9,10"       # FC9:  n_f 7, n_u 2
    - "1,2,5,6"              # FC2:  n_f 4, n_u 3

# The paper tests the combinations on the 60° cone; 0° is the pull angle with the lowest F_p.
fixed:
  surface: cone
  surface_incline_deg: 60
  pull_angle_deg: 0

repetitions: 4               # as for Table I: 11 x 4 = 44 trials

# Fitting and removing spines is the slow step, so the trials are blocked by finger set: each set is
# fitted once and pulled four times in a row (11 fittings in 44 trials, not one before nearly every
# trial as a fully randomised order needs). The blocks run in the order listed above (a fixed scramble
# of the table's order, against wear), and the seed shuffles the repetitions within each block.
order:
  kind: blocked
  by: fingers
  seed: 2

on_error: pause

instructions:
  setup: >-
    Clamp the 60° truncated cone (height 61 mm, base diameter 135 mm, #40 sandpaper) in the
    fixture. Zero the force gauge. Keep the removed spine fingers in numbered order; finger f1 sits
    18° above horizontal and the numbers run counter-clockwise.
  trial: >-
    With fingers {fingers} fitted, seat the gripper centred on the cone, close it, set the pull
    line to {pull_angle_deg}° and pull slowly until it detaches.
  on_change:
    fingers: >-
      Change the fingers: fit exactly fingers {fingers} and remove every other finger, then check
      that each fitted spine moves freely.
