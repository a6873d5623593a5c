"""Bundled XML scenes (data only); locate them with :mod:`steradian.paths`."""
