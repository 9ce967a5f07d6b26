# A pull bench with an IMADA DST / DSV gauge. Try it without hardware:
#   labrun peer imada dynamixel
#   labrun rig check rigs/bench-imada.yaml
# Over USB a DST/DSV runs at 256000 baud with RTS/CTS; over RS-232C at 19200 (as here).
name: bench-imada
description: IMADA DST gauge, Dynamixel gripper servo, recorded camera.
gripper: psg10.yaml

camera:
  driver: playback
  files: [recordings/cone60.db3]

gauge:
  driver: imada
  port: /tmp/suregrip/imada
  series: dst                         # ds2 / dst use the D command; zt (ZTA/ZTS) uses XAR / XAG
  baudrate: 19200

servo:
  driver: dynamixel
  port: /tmp/suregrip/dynamixel
  id: 1

limb:
  driver: sim
