"""`python -m spherical_robot` is the `spherical-robot` command."""
import sys

from .cli import main

sys.exit(main())
