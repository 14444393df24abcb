"""`python -m spherical_robot.fuzz`: the fuzzer's command, as `spherical-robot fuzz`."""
import sys

from ..cli.fuzz import main

sys.exit(main())
