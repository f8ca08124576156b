# sava-valve-driver on a rig over the serial protocol of docs/hardware.md.
/sava_valve_driver:
  ros__parameters:
    backend: serial
    rate_hz: 1000.0
    command_timeout: 0.005
    serial:
      port: /dev/ttyACM0
      baudrate: 921600
