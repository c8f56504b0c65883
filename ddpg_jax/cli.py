"""Argument parsing shared by train.py and eval.py: one-line errors, integer flags."""

from __future__ import annotations

import argparse


class UsageError(Exception):
    """A bad command line; the CLI prints it as one ``error:`` line."""


class Parser(argparse.ArgumentParser):
    """Bad arguments raise UsageError (printed as one line) instead of usage + exit."""

    def error(self, message):
        raise UsageError(message)


def parse_int(text: str) -> int:
    """'4096', '1_000_000' or '1e6'."""
    try:
        return int(text.replace("_", ""))
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}")
    return int(value)
