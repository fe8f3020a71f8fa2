"""Exceptions that the CLI turns into a one-line message and exit status 2."""


class GaitlabError(Exception):
    """A problem the user can fix (bad option, bad file, missing engine). Shown without a traceback."""

    #: The command line's exit status for it (2: a user error; subclasses name their own).
    exit_code: int = 2


class ConfigError(GaitlabError, ValueError):
    """An invalid configuration value, gait file or spec."""


class PluginError(GaitlabError):
    """A plugin that is unknown, failed to import, or violated its contract."""


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for error messages about untrusted input."""
    try:
        text = repr(value)
    except Exception:  # a repr that raises (or recurses too deeply)
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."
