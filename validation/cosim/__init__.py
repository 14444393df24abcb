"""Co-simulation of FMUs: the project's fixed-step master for SSP systems (master), the
robot and controller FMUs in a closed loop (closed_loop) and the heading-control system (system)."""
