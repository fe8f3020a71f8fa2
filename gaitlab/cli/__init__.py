"""The ``gaitlab`` command line: :mod:`gaitlab.cli.app` holds the group and the error handling, one module
per command group beside it (``run``, ``inspection``, ``validate``, ``tools``, ``adapt``, ``render``, ``robot``),
with their shared option parsing (:mod:`~gaitlab.cli.options`) and progress display
(:mod:`~gaitlab.cli.progress`)."""

from gaitlab.cli.app import cli, main

__all__ = ["cli", "main"]
