"""Benchmarks that print their figures: the engines on the turning manoeuvre (engines)
and the campaign's serial loop against Dask (campaign)."""
