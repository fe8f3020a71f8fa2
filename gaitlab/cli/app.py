"""The ``gaitlab`` command line. Thin: parses options, builds configs, calls :mod:`gaitlab.core`.

Every error ends in one line on stderr; ``gaitlab --debug ...`` (or GAITLAB_DEBUG=1) shows the traceback
instead. Exit status:

* 0: done;
* 1: internal error (a bug in gaitlab itself);
* 2: user error: a bad option, file, run folder or plugin name, a missing engine, a budget exceeded, a file
  that cannot be written (a full disk: the file and ``ENOSPC`` / ``EFBIG`` named), a run folder in use;
* 3: worker processes died twice on the same batch (the run folder can be resumed);
* 4: a plugin raised, or returned a value of the wrong kind: ``<kind> '<name>' (package <dist>) raised
  <Type>: <message>`` (:mod:`gaitlab.api.faults`);
* 130: interrupted (Ctrl-C).
"""

from __future__ import annotations

import logging
import os
import sys
import traceback
import warnings

import click

from gaitlab import __version__
from gaitlab.api.errors import ConfigError, GaitlabError

EXIT_USAGE = 2


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gaitlab")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
def cli(debug: bool) -> None:
    """gaitlab: evolve and learn gaits for (damaged) legged robots on MuJoCo and PyBullet."""


# ------------------------------------------------------------------------ the commands, one module a group
# Each module imports only click and the contracts at module level (engines and matplotlib inside the
# command), so 'gaitlab --help' stays fast.
def _add_commands() -> None:
    from gaitlab.cli import adapt, inspection, render, robot, run, tools, validate
    from gaitlab.cli.options import finite_float_options

    for command in (run.run, run.resume, run.runs, inspection.eval_cmd, inspection.plugins, inspection.scenarios,
                    validate.validate, tools.gaits, tools.plot, tools.compare, adapt.adapt, adapt.bench, adapt.priors,
                    render.render, render.report, render.view, robot.robot_group, robot.inspect_cmd):
        finite_float_options(command)
        cli.add_command(command)


_add_commands()


# ------------------------------------------------------------------------------------------ main
def _load_plugin_commands() -> None:
    """Let plugins add commands (``gaitlab_register_commands``); a failing plugin is skipped."""
    if os.environ.get("GAITLAB_NO_PLUGIN_COMMANDS"):
        return
    try:
        from gaitlab.engine.registry import call_lifecycle, get_plugin_manager

        pm, _ = get_plugin_manager()
        for err in call_lifecycle(pm, "gaitlab_register_commands", cli=cli):
            print(f"gaitlab: warning: {err}", file=sys.stderr)
    except Exception as exc:  # never let a plugin break the CLI
        print(f"gaitlab: warning: plugin commands not loaded: {exc}", file=sys.stderr)


class _StderrHandler(logging.Handler):
    """Records of the ``gaitlab`` logger as ``gaitlab: warning: ...`` lines on the current stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(f"gaitlab: {record.levelname.lower()}: {record.getMessage()}", file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never break a run
            self.handleError(record)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.warn`` from any code (plugins' hooks included): one prefixed line on stderr."""
    print(f"gaitlab: warning: {category.__name__}: {message}", file=sys.stderr)


def _setup_warnings() -> None:
    logger = logging.getLogger("gaitlab")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        logger.addHandler(_StderrHandler(logging.WARNING))
    logger.propagate = False
    warnings.showwarning = _show_warning


def _os_error(exc: OSError) -> str:
    """One line for an OSError: the file, the cause and its errno name (``ENOSPC``, ``EFBIG``, ...)."""
    import errno

    name = errno.errorcode.get(exc.errno or 0, "")
    where = f"{exc.filename!r}: " if exc.filename else ""
    cause = exc.strerror or str(exc) or type(exc).__name__
    return f"{where}{cause}{f' ({name})' if name else ''}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script: one-line errors, exit status 2 for user errors."""
    args = list(sys.argv[1:] if argv is None else argv)
    _setup_warnings()
    # --debug is an option of the group: only the words before the subcommand count
    head = args[: next((i for i, a in enumerate(args) if not a.startswith("-")), len(args))]
    debug = "--debug" in head or bool(os.environ.get("GAITLAB_DEBUG"))
    _load_plugin_commands()
    try:
        rv = cli.main(args=args, prog_name="gaitlab", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except click.exceptions.Abort:
        print("gaitlab: aborted", file=sys.stderr)
        return 130
    except click.ClickException as exc:
        if debug:
            traceback.print_exc()
        print(f"gaitlab: error: {exc.format_message()}", file=sys.stderr)
        return exc.exit_code
    except GaitlabError as exc:
        if debug:
            traceback.print_exc()
        print(f"gaitlab: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:  # a file that cannot be written or read (a full disk, ...): the user's to fix
        if debug:
            traceback.print_exc()
        print(f"gaitlab: error: {_os_error(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("gaitlab: interrupted; the run folder holds the last finished generation "
              "('gaitlab resume RUN_DIR' continues it)", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        print(f"gaitlab: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return 1


__all__ = ["ConfigError", "cli", "main"]

if __name__ == "__main__":
    sys.exit(main())
