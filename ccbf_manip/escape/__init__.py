"""Escape benchmark suites, OMPL oracle and Dask runner (issue 12)."""
