"""Errors for bad input: they name the file, the line and what was expected.

The command line turns an :class:`InputError` into one line on stderr and exit
status 2, never a traceback.
"""

import difflib
from typing import Iterable, Optional


class InputError(Exception):
    """A user-supplied file or value is malformed.

    Attributes:
        path: the file (or ``"<cli>"`` for a command-line value).
        line: 1-based line number, or None when the whole file is at fault.
        field: the name of the offending field, or None.
        message: what was expected.
    """

    def __init__(self, path: str, message: str, line: Optional[int] = None,
                 field: Optional[str] = None) -> None:
        self.path = str(path)
        self.line = line
        self.field = field
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.path
        if self.line is not None:
            where += f":{self.line}"
        if self.field:
            where += f": {self.field}"
        return f"{where}: {self.message}"


def did_you_mean(name: object, choices: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the choice closest to a misspelt
    ``name`` (difflib's ratio at least 0.6), or ``""`` when none is close;
    it goes after "unknown ..." in a message that then lists every choice."""
    close = difflib.get_close_matches(str(name), list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""
