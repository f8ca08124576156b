# Realtime (wall-clock) hardware-in-the-loop run: the plant (or sava-valve-driver on a rig) steps at 1 kHz,
# the controller answers each state at once, the watchdog sends the valves to the passive opening after
# 5 ms without a valid command.
/**:
  ros__parameters:
    model: lumped
/sava_plant:
  ros__parameters:
    mode: realtime
    duration: 60.0
    command_timeout: 0.005
/sava_controller:
  ros__parameters:
    mode: realtime
    controller: lyapunov
    case: both
    max_state_age: 0.005
/sava_road:
  ros__parameters:
    mode: realtime
    road: iso8608-C
    speed_kmh: 50.0
    duration: 60.0
    rate_hz: 1000.0
