"""Helpers every layer shares: atomic file writes, the run manifest, progress lines, plots."""
