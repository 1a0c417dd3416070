"""The library's typed errors. None of them speaks in command-line flags: `cli.py` turns them
into messages and exit codes (an `InputError` is exit 2, a `RunError` exit 2 too: nothing ran).
"""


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
