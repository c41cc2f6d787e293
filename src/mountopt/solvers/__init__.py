"""Solvers that take a model: the periodic steady state (collocation, shooting) and the
transient simulation."""
