"""Checks of an answer: convergence diagnostics, calibration on twins, findings."""
