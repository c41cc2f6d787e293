"""Figures at the edge: matplotlib is imported only inside the plotting functions."""
