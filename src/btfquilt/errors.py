"""The one error type that btfquilt raises for expected failures (bad input, refused output),
and the one warning type for what runs but is likely not what was meant (a black frame).

The CLI prints an error's message and exits non-zero without a traceback; anything else is a bug.
It prints a warning on one line of stderr and goes on.
"""

from __future__ import annotations

from collections.abc import Iterable
from os import PathLike

__all__ = ["BtfquiltError", "BtfquiltWarning", "did_you_mean"]


class BtfquiltError(Exception):
    """An expected failure, with a message that names the file, the field and what was expected.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : path-like or URL, optional
        The file or store concerned (its ``str``); prefixed to the message.
    field : str, optional
        The field, attribute or argument concerned.
    """

    def __init__(
        self, message: str, *, path: str | PathLike[str] | object = None, field: str | None = None
    ) -> None:
        self.path = None if path is None else str(path)
        self.field = field
        where = ": ".join(s for s in (self.path, field) if s)
        super().__init__(f"{where}: {message}" if where else message)


class BtfquiltWarning(UserWarning):
    """Input that works but likely not as meant: a light that lights nothing, a black frame.

    The message says what and why, on one line.
    """


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``"; did you mean 'X'?"`` with the choice nearest to a mistyped ``word``, or "" when none
    is near: the end of a message that refuses ``word``.

    >>> did_you_mean("pebles", ["beetle", "pebbles", "weave"])
    "; did you mean 'pebbles'?"
    """
    import difflib

    near = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {near[0]!r}?" if near else ""
