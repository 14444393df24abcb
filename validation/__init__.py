"""Build, simulate and cross-check the spherical robot FMU (Singhal et al.)."""
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FMU_SRC = REPO / "fmu_src"
