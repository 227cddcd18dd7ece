"""The statistics of the diagnosis: hypothesis tests, the noise model, the likelihood and its fit, residual measures and sensitivity."""
