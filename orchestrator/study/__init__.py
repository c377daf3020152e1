"""Studying runs: sweeps, critical delay, theory, the comparison method, reports and the design-condition check."""
