"""Fitting: the fit problem (residuals, weighting), the optimiser (multi-start) and criteria."""
