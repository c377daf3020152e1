"""Commands of many runs or of none: the delay sweep, the benchmark, the paper's design conditions."""
