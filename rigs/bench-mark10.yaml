# A pull bench: Mark-10 Series 5/7 gauge, Dynamixel XL330 closing the gripper, recorded camera frames.
# Try it without hardware:   labrun peer mark10 dynamixel     (in one terminal; serves until Ctrl-C)
#                            labrun rig check rigs/bench-mark10.yaml
#                            labrun protocols/pull_cone.yaml --rig rigs/bench-mark10.yaml --yes
# At the real bench, point the ports at the devices (ls /dev/serial/by-id/) and set the servo's
# open / close positions by jogging the gripper (labrun rig check prints its position).
name: bench-mark10
description: Mark-10 gauge over USB, Dynamixel gripper servo, camera replayed from a recording.
gripper: psg10.yaml

camera:
  driver: playback
  files: [recordings/cone60.db3]      # a 60° cone the simulator rendered (`labrun record` of rigs/sim.yaml):
                                      # a run that uses the camera is simulated; record your wall for real frames

gauge:
  driver: mark10
  port: /tmp/suregrip/mark10          # e.g. /dev/serial/by-id/usb-Mark-10_...-if00
  baudrate: 115200                    # the gauge's menu setting (factory 115200)
  stream: true                        # AOUTn streaming at the protocol's rate (at most 250 lines/s)
  unit: N                             # sent on connect; readings reach the runner as tension in N anyway

servo:
  driver: dynamixel
  port: /tmp/suregrip/dynamixel       # e.g. /dev/serial/by-id/usb-ROBOTIS_U2D2_...-if00-port0
  baudrate: 57600
  id: 1
  open_position: 2048                 # pulses (4096 per turn)
  close_position: 3072                # past the closed gripper: it stalls on the hold
  grip_current_mA: 300                # current-based position mode: the squeeze
  grip_detect_mA: 150                 # |present current| at or above this = holding

limb:
  driver: sim                         # the pull protocols do not move a limb
