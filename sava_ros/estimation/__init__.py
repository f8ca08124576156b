"""State estimation for rigs: a steady-state Kalman filter on the passive linearisation (docs/estimation.md)."""
