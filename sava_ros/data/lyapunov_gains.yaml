weights:
  lumped:
  - 0.0892613
  - 28.691
  - 1144.21
  - 274.156
  - 0.0121321
  - 0.023145
  - 0.000767432
  - 41.5948
  iso:
  - 0.0171432
  - 0.0158058
  - 0.000804017
  - 0.878537
  - 24.9872
  - 4.37712
  - 0.00180479
  - 0.0533189
  - 0.162284
  - 0.579784
  - 0.782524
state_order:
  lumped:
  - x_a
  - x_s
  - x_u
  - v_a
  - v_s
  - v_u
  - dP1
  - dP2
  iso:
  - x_h
  - x_b
  - x_a
  - x_s
  - x_u
  - v_h
  - v_b
  - v_s
  - v_u
  - dP1
  - dP2
provenance:
  method: scipy.optimize.differential_evolution over log10 of the diagonal weights
    W in A^T Q + Q A = -W (scaled coordinates), bounds [-4.0, 4.0], maxiter 25, popsize
    12
  objective: mean over roads (swell, white-noise) and cases 2-4 of (peak + RMS seat
    acceleration) / (2 x passive) + 10.0 x rattle-space excess + 10.0 x tyre-force
    RMS increase beyond 5% of passive
  roads:
    swell:
      speed_kmh: 50.0
      duration_s: 5.0
    white-noise:
      duration_s: 20.0
      seed: 0
  seed: 0
  scores:
    lumped:
      objective_unit_weights: 0.9966
      objective_tuned: 0.7854
      evaluations: 3328
    iso:
      objective_unit_weights: 0.8707
      objective_tuned: 0.803
      evaluations: 6656
  code_revision: 37989ba 2026-12-13T09:19:58+00:00
  tuned_on: '2026-12-13'
