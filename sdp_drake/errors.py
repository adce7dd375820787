"""The error a command raises for bad user input; `sdp-drake` prints it as one line, exit status 2."""

from __future__ import annotations


class CliError(Exception):
    """An error caused by the user's input: printed as one line, exit status 2."""
