"""Parametric studies (runner, table), the calibration of the bond strength (calibration) and the study's reproduction report (reproduction)."""
