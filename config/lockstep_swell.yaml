# Lockstep (sim-time) experiment: TEST 1, swell at 50 km/h, Lyapunov control of both SAVAs.
# Run each node with --ros-args --params-file config/lockstep_swell.yaml, or use `sava graph`.
# Parameters of every node: docs/node_parameters.md.
/**:
  ros__parameters:
    model: lumped
    integration:
      control_rate_hz: 1000.0
/sava_plant:
  ros__parameters:
    mode: lockstep
    duration: 5.0
    command_timeout: 0.005
    min_state_subscribers: 1
/sava_controller:
  ros__parameters:
    mode: lockstep
    controller: lyapunov
    case: both
/sava_road:
  ros__parameters:
    mode: lockstep
    road: swell
    speed_kmh: 50.0
    rate_hz: 1000.0
