"""Parameter sweeps and Monte Carlo studies (placeholder)."""
