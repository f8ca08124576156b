"""Studies over many simulations: tuning the controller weights (``sava tune``)."""
