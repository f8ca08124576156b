# Example design study for `sava sweep` (docs/studies.md): how does the case-4 gain of the Lyapunov
# controller depend on the valve's minimum opening (A_vmin / A_vmax, both SAVAs) and on the oil's bulk
# modulus, which the paper does not give? 5 x 4 grid = 20 points, each run also passive for the reduction.
#
#   sava sweep config/sweeps/sweep_example.yaml --out out/sweep_example            # local cluster, one worker per core
#   sava sweep config/sweeps/sweep_example.yaml --out out/sweep_example --scheduler tcp://head:8786
name: case-4 gain vs A_vmin ratio and bulk modulus
base:
  model: lumped            # TEST 1 (lumped occupant); iso = TEST 2
  controller: lyapunov
  case: both               # case 4: SAVA suspension / SAVA seat
  road: white-noise
  speed_kmh: 50.0
  seed: 0                  # the same road record at every point
  duration: 20.0           # s, per run
design: grid
axes:
  sava.A_vmin_ratio: [0.2, 0.25, 0.3333, 0.4, 0.45]   # 0.5 is infeasible: the passive opening falls below A_vmin
  fluid.beta: [0.5e+9, 1.0e+9, 1.5e+9, 2.0e+9]        # Pa (write 1.0e+9: YAML reads 1e9 as text; both are accepted)
report:
  metric: wk_rms           # comfort metric of the main effects, heat map and Pareto front
