"""The ``inspectsdk`` command line: ``inspectsdk plan pen_holder``, ``inspectsdk parts list``.

Every argument is checked before any heavy work. Exit codes:

- 0: done.
- 1: an internal error (a bug: please report it; ``-v`` prints the traceback).
- 2: bad input, or a failure the message explains; nothing is written.
- 3: the plan is incomplete (a pass stopped early) or its scan has no valid point: the
  metrics, the scan and the report are written for inspection, no robot program.
- 130: interrupted (Ctrl-C); 143: terminated (SIGTERM). Temporary files are removed and no
  output is changed.

``plan --out DIR`` writes into DIR file by file and never deletes or overwrites a file that
inspectsdk did not write there (:class:`~inspectsdk.outputs.OutputFolder`).
"""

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
