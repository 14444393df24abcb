"""spherical-robot: build the FMUs, simulate the paper's manoeuvre, cross-check with MuJoCo,
benchmark the engines, fuzz the FMI interface.

The only place that knows argparse, option spellings, exit statuses and printing: one module
per command group (build, simulate, crosscheck, analysis, identify, campaign, bench, fuzz), each adding
its commands to the parser and calling the library; the library raises exceptions that name
its parameters (spherical_robot.errors), which main() turns into the option's name and exit
status 2. Nothing in the package imports this one."""
from __future__ import annotations

import argparse
import sys

from ..errors import InvalidValue, MissingDependency
from . import analysis, bench, build, campaign, crosscheck, fuzz, identify, simulate

GROUPS = (build, simulate, crosscheck, bench, analysis, identify, campaign, fuzz)
# a library parameter whose option is not --NAME (with - for _)
OPTIONS = {"beta_ref": "--beta", "psi_dot_ref": "--psi-dot"}
BAD_INPUT = 2       # the command's input is wrong or missing (1: a check failed)


def option(parameter: str) -> str:
    """The option that sets a library parameter."""
    return OPTIONS.get(parameter, "--" + parameter.replace("_", "-"))


class _DefaultsFormatter(argparse.HelpFormatter):
    """Each option's help ends with its default, where it has one its help does not already name;
    in a command's description and epilog, a paragraph of indented lines keeps its lines (the
    scenario list, one a line), the others are filled as argparse fills them."""

    def _fill_text(self, text, width, indent):
        return "\n\n".join(part if any(line.startswith("  ") for line in part.splitlines())
                             else super(_DefaultsFormatter, self)._fill_text(part, width, indent)
                             for part in text.split("\n\n"))

    def _get_help_string(self, action):
        text = (action.help or "").strip()
        if (action.option_strings and action.default not in (None, False, argparse.SUPPRESS)
                and "default" not in text):
            text = f"{text} (default: %(default)s)".strip()
        return text


class _CommandParser(argparse.ArgumentParser):
    """A command's parser: its --help shows the defaults (_DefaultsFormatter)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def add_argument(self, *args, **kwargs):
        if kwargs.get("help") is None and kwargs.get("default") not in (None, False):
            kwargs["help"] = "(default: %(default)s)"     # argparse prints no line for an option without help
        return super().add_argument(*args, **kwargs)


def parser() -> argparse.ArgumentParser:
    from .. import __version__
    p = argparse.ArgumentParser(prog="spherical-robot", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_CommandParser)
    for group in GROUPS:
        group.add_parsers(sub)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except InvalidValue as e:
        print(f"spherical-robot {args.command}: {option(e.name)} {e.value}: expected {e.expected}", file=sys.stderr)
        return BAD_INPUT
    except MissingDependency as e:
        print(f"spherical-robot {args.command}: {e}", file=sys.stderr)
        return 1
    except SystemExit as e:
        if isinstance(e.code, int):      # an exit status chosen after printing why: main returns it
            return e.code
        raise


if __name__ == "__main__":
    sys.exit(main())
