"""Helpers every layer shares: atomic file writes, CSV tables, the run manifest, progress lines, plots, the series rule of stiffness."""
