# Gripping-state determination (paper 001, Sec. 4.3-4.4, Fig. 6-8): after closing or opening the
# gripper the limb moves in a straight line while the hand-eye camera tracks it by visual odometry;
# the evaluation function W_n of commanded vs seen velocity tells a hooked gripper (the limb barely
# moves, W near 1) from a free one. Its minima and maxima per case give the thresholds W_th.
name: grip_state
title: Grip-state determination from commanded and observed limb motion (W_th grasp and release)
citation: "Uno et al.: Terrain Sensing and Gripping State Determination by a Hand-Eye Camera of a Climbing Robot for Lunar Skylight Exploration"

procedure:
  kind: grip_state
  move_mm: [0.0, 20.0, 0.0]  # "move in a straight line for 5 seconds": 20 mm up the wall (world +y)
  duration_s: 5.0
  rate_hz: 30.0              # camera frame rate, so one R_n per frame
  window: 10                 # N of the weighted moving average W_n (eq. 2)
  baseline_s: 0.2            # velocities are differences of positions 0.2 s apart
  # Trials recorded by another robot stack (`labrun import grip_state.yaml INDEX.csv`): where to find
  # the commanded and the visual-odometry positions. These are the defaults; uncomment to change them.
  # recorded:
  #   desired_topic: /desired_pose           # geometry_msgs/PoseStamped
  #   desired_position: pose.position
  #   odometry_topic: /odom                  # nav_msgs/Odometry or geometry_msgs/PoseWithCovarianceStamped
  #   odometry_position: pose.pose.position
  #   odometry_variance: pose.covariance[0]  # x variance; [0,7,14] = mean of x, y, z
  #   # variance_mm2: 0.0025                 # a constant instead, for stacks that publish no covariance
  #   units: m                               # of bag positions (ROS: metres); CSV files are in mm
  #   time: header                           # header stamp, or bag (when the bag recorded the message)
  #   csv:                                   # column names of CSV trials, one row per sample
  #     t_s: t_s
  #     desired_mm: [des_x_mm, des_y_mm, des_z_mm]
  #     odometry_mm: [vo_x_mm, vo_y_mm, vo_z_mm]
  #     var_mm2: var_mm2

# The four cases of Fig. 3: closed on the hold (hooked or not) and opened (released or still caught).
factors:
  case: [grasp_success, grasp_fail, release_success, release_fail]

repetitions: 5               # "five times in each Case": 4 x 5 = 20 trials

# Setting up a case means placing the gripper by hand in a particular way; block by case so that
# happens four times, in a shuffled order within each block of five.
order:
  kind: blocked
  by: case
  seed: 4

on_error: pause

instructions:
  setup: >-
    Mount the hand-eye camera on the left front limb, looking at the gripper and the wall. Check that
    visual odometry tracks before the first trial.
  trial: >-
    Case {case}: keep clear of the limb and confirm; it moves 20 mm up the wall in 5 s, then back to its start.
  on_change:
    case: >-
      Set up case {case}. grasp_success: close the gripper on the hold so that the spines hook.
      grasp_fail: close it where the spines cannot hook (beside the hold or on a smooth patch).
      release_success: open the gripper fully with every spine clear of the hold. release_fail:
      open it with one spine still caught on the hold (Fig. 3d).
