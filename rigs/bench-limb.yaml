# A grip-state bench: a 3-joint climbing-robot leg of Dynamixel XM430s (ids 2, 3, 4 on one bus) moves
# the gripper in straight lines; the Dynamixel gripper servo (id 1) closes and opens it.
#   labrun rig check rigs/bench-limb.yaml
#   labrun protocols/<a grip_state protocol>.yaml --rig rigs/bench-limb.yaml
# Odometry is the encoders' (FK of the measured joints): a hooked gripper stalls the joints, so the
# measured line stops short of the commanded one and W rises towards 1.
# At the real bench: set the ports (ls /dev/serial/by-id/), then calibrate zero_position and direction
# by jogging each joint to the DH zero (femur and tibia in line, leg pointing along world x) and
# reading its present position (`labrun rig check` prints the pose).
name: bench-limb
description: Dynamixel 3-joint leg (XM430, ids 2-4) with encoder odometry, Dynamixel gripper servo.
gripper: psg10.yaml

camera:
  driver: sim                         # the grip-state procedure does not use frames yet

gauge:
  driver: sim                         # the grip-state procedure does not pull

servo:
  driver: dynamixel
  # The gripper servo shares the leg's bus (daisy-chained, one U2D2, id 1): the servo and the limb open
  # the same port as two driver objects. That works because one thread uses them in turn, as the runner
  # does (close the gripper, then move the leg); the two have no lock in common, so nothing may drive
  # them from two threads at once. A second U2D2 and port for the gripper lifts that restriction.
  port: /tmp/suregrip/dynamixel       # e.g. /dev/serial/by-id/usb-ROBOTIS_U2D2_...-if00-port0
  baudrate: 57600
  id: 1
  open_position: 2048
  close_position: 3072
  grip_current_mA: 300
  grip_detect_mA: 150

limb:
  driver: dynamixel
  port: /tmp/suregrip/dynamixel       # the same bus as the gripper servo
  baudrate: 57600
  ids: [2, 3, 4]                      # hip yaw, hip pitch, knee; base to tool
  # Standard DH, T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha). Frame 0 sits on the hip with z0
  # out of the wall, so joint 1 swings the leg in the wall plane; alpha 90° turns joints 2 and 3 to axes
  # parallel to the wall, lifting the foot off it or pressing it on.
  dh:
    - {a_mm: 40.0, alpha_deg: 90.0, d_mm: 0.0, theta_offset_deg: 0.0}    # coxa, hip yaw -> hip pitch
    - {a_mm: 120.0, alpha_deg: 0.0, d_mm: 0.0, theta_offset_deg: 0.0}    # femur
    - {a_mm: 140.0, alpha_deg: 0.0, d_mm: 0.0, theta_offset_deg: 0.0}    # tibia, to the gripper centre
  # Present position at joint angle 0. With these values a leg resting at 2048 everywhere stands at
  # q = (0°, +30°, -90°): femur raised 30° off the wall plane, knee bent 90° down towards the wall.
  zero_position: [2048, 1707, 3072]
  direction: [1, 1, 1]                # -1 for a servo mounted the other way round
  limits_deg:                         # the servos' Min / Max Position Limits (52 / 48) are set from these
    - [-60.0, 60.0]
    - [-20.0, 90.0]
    - [-150.0, -20.0]                 # never straight: a stretched knee is a singularity
  base_rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]    # hip frame = world axes (x along the wall, y up, z out)
  damping: 0.05                       # DLS lambda = 0.05 x 300 mm reach
  settle_s: 0.2                       # sample 0.2 s more after each move, goal held
  plan_tolerance_mm: 0.5              # refuse a line the planned joints would miss by more than this
  # odometry_var_mm2: 0.01            # absent: from the encoders' 1-pulse quantisation (~0.004 mm^2 here)
  reply_timeout_s: 0.1
