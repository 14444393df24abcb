"""Many runs on Dask: the cluster (cluster), the cross-check campaign over drawn robots
(runs), wobble and precession maps (maps) and their reports (report)."""
