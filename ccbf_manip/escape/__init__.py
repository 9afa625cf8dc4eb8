"""Escape benchmark suites, OMPL oracle and Dask runner."""
