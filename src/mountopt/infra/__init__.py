"""What every layer may use and none is about: the caches of compiled code and of
derived Functions, the heap setting, progress bars, option grids."""
