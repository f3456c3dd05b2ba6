"""The ``inspectsdk`` command line: ``main`` and its exit codes (documented in
:mod:`inspectsdk.cli.main`, the text of ``inspectsdk --help``, and in docs/outputs.md)."""

from .common import (
    EXIT_ERROR,
    EXIT_INCOMPLETE,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    MAX_PROFILES,
)
from .main import build_parser, main

__all__ = [
    "EXIT_ERROR",
    "EXIT_INCOMPLETE",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "MAX_PROFILES",
    "build_parser",
    "main",
]
