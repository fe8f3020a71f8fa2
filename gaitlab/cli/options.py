"""Option parsing shared by the commands: ``K=V,...`` options and a saved config under the command line."""

from __future__ import annotations

import math

import click

from gaitlab.api.errors import ConfigError


class _Finite(click.types.FloatParamType):
    """Mixed into a float option's type (click's ``float`` or a ``FloatRange``): the number must be finite, so
    ``--duration inf`` or ``--fps nan`` is refused as a usage error naming the option (exit 2)."""

    def convert(self, value, param, ctx):
        number = super().convert(value, param, ctx)
        if number is not None and not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


_FINITE_TYPES: dict[type, type] = {}


def finite_float_options(command: click.Command) -> None:
    """Make every float option of ``command`` (and of its subcommands) refuse NaN and infinities: no command
    of gaitlab has a float option where they mean something. The option's type keeps its class (a
    ``FloatRange`` still shows its range in ``--help``), with :class:`_Finite` mixed in."""
    import copy

    for param in command.params:
        cls = type(param.type)
        if isinstance(param.type, click.types.FloatParamType) and not isinstance(param.type, _Finite):
            finite = _FINITE_TYPES.setdefault(cls, type(f"Finite{cls.__name__}", (_Finite, cls), {}))
            param.type = copy.copy(param.type)
            param.type.__class__ = finite
    for sub in (command.commands.values() if isinstance(command, click.Group) else ()):
        finite_float_options(sub)


def _kv(ctx, param, value):
    """click callback: ``"a=1,b=x"`` -> dict, merged over repeated options."""
    from gaitlab.api.config import parse_kv

    out: dict = {}
    for item in value or ():
        out.update(parse_kv(item, f"option {param.opts[0]}"))
    return out


#: RunConfig dict fields -> the 'run' options that fill them (CLI keys override the file's keys).
_CONFIG_DICT_OPTIONS = {
    "backend_config": ("backend_opt", "timestep"),
    "optimizer_config": ("optimizer_opt", "pop_size", "init"),
    "controller_config": ("controller_opt",),
    "fitness_config": ("fitness_opt",),
    "executor_config": ("executor_opt", "address"),
}


def _with_config_file(path, cfg, ctx):
    """``cfg`` (built from the command line) laid over the RunConfig in the JSON file ``path``: a field
    comes from the command line only if one of its options was given there."""
    import dataclasses

    from click.core import ParameterSource

    from gaitlab.api.config import build_config, load_json_file

    data = load_json_file(path, "config file")
    if isinstance(data, dict) and isinstance(data.get("config"), dict) and "versions" in data:
        data = data["config"]  # a run folder's config.json
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r}: expected a JSON object, got {type(data).__name__}")
    given = {k for k in ctx.params if ctx.get_parameter_source(k) not in (ParameterSource.DEFAULT, None)}
    if "address" in given:
        given.add("executor")
    merged = dict(data)
    cli_values = cfg.to_dict()
    for f in dataclasses.fields(cfg):
        opts = _CONFIG_DICT_OPTIONS.get(f.name)
        if opts is None:
            if f.name in given:
                merged[f.name] = cli_values[f.name]
        elif given & set(opts):
            base = data.get(f.name, {})
            merged[f.name] = {**base, **cli_values[f.name]} if isinstance(base, dict) else cli_values[f.name]
    return build_config(type(cfg), merged, f"config file {str(path)!r}")


def run_reports(no_report: bool):
    """The ``run_report(path)`` callable a study command gives its study (:mod:`gaitlab.studies.links`): it
    writes a finished run folder's report (report.html, report.md; no clip: ``gaitlab report RUN`` adds one)
    unless it is newer than the run's last generation; None with ``--no-report`` or GAITLAB_NO_REPORT=1. A
    report that cannot be made is a warning: the study goes on."""
    import os

    if no_report or os.environ.get("GAITLAB_NO_REPORT", "") not in ("", "0"):
        return None
    from gaitlab.reports.run_report import ReportOptions, report_or_warning

    def write(path) -> None:
        page, metrics = path / "report.html", path / "metrics.jsonl"
        if page.is_file() and metrics.is_file() and page.stat().st_mtime >= metrics.stat().st_mtime:
            return
        _, why = report_or_warning(path, ReportOptions(clip=False))
        if why is not None:
            click.echo(f"gaitlab: warning: {path}: {why}", err=True)

    return write
