"""The library's typed errors. None of them speaks in command-line flags: `cli.py` turns them
into messages and exit codes (an `InputError` is exit 2, a `RunError` exit 2 too: nothing ran).
"""

import difflib
from collections.abc import Iterable


class InputError(ValueError):
    """Bad input from the user; the message names the file or option, the field and the rule."""


class ConfigError(InputError):
    """A bad config, override or case: the message names the file, the field and the rule."""


class SelectionError(InputError):
    """A bad selection of results (a where, subject-to, by or stat expression, a column)."""


class ResultsError(InputError):
    """A results directory or file that is missing, unreadable or not ours."""


class RunError(RuntimeError):
    """A run that cannot start or go on (busy or foreign directory, unwritable disk)."""


class OutputError(RuntimeError):
    """A file the user asked for cannot be written (OSError, unknown format)."""


class UnusualValueWarning(UserWarning):
    """A value accepted, but outside its field's typical range (a likely unit slip: 5 s typed
    for 5 ms); `path` is the field. The CLI shows each field's once, on stderr."""

    def __init__(self, message: str, path: str = ""):
        super().__init__(message)
        self.path = path


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """' did you mean payload.force?' for the closest candidate (case aside); '' for none."""
    candidates = list(dict.fromkeys(candidates))
    by_lower = {c.lower(): c for c in candidates}
    if name.lower() in by_lower and by_lower[name.lower()] != name:
        return f" did you mean {by_lower[name.lower()]}?"
    close = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.6)
    return f" did you mean {by_lower[close[0]]}?" if close else ""
