# A pull bench whose load cell sits behind a Modbus transmitter (here Modbus TCP; RTU needs only
# transport: rtu and port: /dev/ttyUSB0). Try it without hardware:
#   labrun peer modbus-tcp dynamixel
#   labrun rig check rigs/bench-modbus.yaml
# Every vendor maps its registers differently: copy address, data type, word order, decimals and
# tare register from the transmitter's manual (the peer uses HR 0-1 float32, tare 0xAA55 -> HR 10).
name: bench-modbus
description: Load cell on a Modbus TCP transmitter, Dynamixel gripper servo, recorded camera.
gripper: psg10.yaml

camera:
  driver: playback
  files: [recordings/cone60.db3]

gauge:
  driver: modbus
  transport: tcp
  host: 127.0.0.1
  tcp_port: 5020
  device_id: 1
  address: 0                          # first register of the value, 0-based as on the wire
  register_kind: holding
  data_type: float32
  word_order: big                     # high word first (ABCD); little for CDAB devices
  unit: N
  tension_sign: 1
  tare_address: 10                    # zero() writes tare_value here
  tare_value: 43605                   # 0xAA55

servo:
  driver: dynamixel
  port: /tmp/suregrip/dynamixel
  id: 1

limb:
  driver: sim
