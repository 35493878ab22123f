"""What qpp says to the person at the terminal: one line on stderr, never a URI's password.

Job logs go through `logging`; these are the lines of the command-line tools (a cold compile, the sweep's
progress and summary, ``error: ...``).
"""

from __future__ import annotations

import sys

MAX_LINE = 2000
"""An error line longer than this is cut (a message that quotes a whole config stays readable)."""


def error_text(e: BaseException | str) -> str:
    """`e` as one line: whitespace folded, a URI's user info removed, at most `MAX_LINE` characters."""
    from qpp.tracking import scrub

    text = scrub(" ".join(str(e).split()))
    return text if len(text) <= MAX_LINE else text[:MAX_LINE - 3] + "..."


def say(message: str) -> None:
    """A line for the user on stderr (a URI's user info removed)."""
    from qpp.tracking import scrub

    sys.stderr.write(scrub(message.rstrip("\n")) + "\n")
    sys.stderr.flush()
