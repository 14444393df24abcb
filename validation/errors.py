"""The exceptions the library raises for a caller to map: each names what was wrong in the
library's words (a parameter and its value), so that the CLI can name its own option for it and
choose the exit status, and a Python caller can catch it by kind."""
from __future__ import annotations


class InvalidValue(ValueError):
    """A value outside what a function takes: `name` (the parameter, as the function names
    it), `value` and what was `expected`."""

    def __init__(self, name: str, value, expected: str):
        self.name, self.value, self.expected = name, value, expected
        super().__init__(f"{name} = {value!r}: expected {expected}")


class MissingDependency(ImportError):
    """A package the installation lacks; the message says which and how to install it."""
