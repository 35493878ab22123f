"""The one base class of a user's mistake (a config key, a map file, the tracking store, an output folder).

Entry points turn a `QppError` into one ``error: ...`` line on stderr and exit status 2, never a traceback
(`pipelines.cli`). Each kind keeps its built-in base (``ValueError`` for configs and maps, ``RuntimeError``
for stores and folders) so that callers that catch those keep working.
"""

from __future__ import annotations

EXIT_USER_ERROR = 2
"""The exit status of a user's mistake."""


def one_line(message: object) -> str:
    """`message` with every run of whitespace (newlines too) folded into one space."""
    return " ".join(str(message).split())


class QppError(Exception):
    """A user's mistake: its message is one line naming the file, line or key that is wrong."""

    exit_code = EXIT_USER_ERROR

    def __init__(self, message: object = ""):
        super().__init__(one_line(message))
