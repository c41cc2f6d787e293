"""Runs over many solves: sweeps, Pareto fronts, robustness studies and order maps
(plans, runners, recorders; resumable, parallel)."""
