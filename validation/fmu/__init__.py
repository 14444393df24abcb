"""The FMU itself from Python: building the archives (build, glibc_baseline, icon, resources),
loading and calling a binary (fmi), and SSP packages (ssp)."""
