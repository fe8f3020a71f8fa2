"""Every code snippet of README.md and docs/*.md runs, so the docs cannot drift from the code:

* each ```python block is executed, the blocks of one page in order in one namespace (as a reader would
  paste them; ``OUT`` is a fresh folder, ``hookimpl`` is imported);
* each ``gaitlab ...`` command of a ```bash / ```sh block is parsed by the command line itself (the
  subcommand exists and takes those options; a placeholder path such as ``runs/<run>`` may not exist);
* the plugin guide's optimizer package (the blocks marked ``<!-- file: PATH -->`` in docs/plugins.md) is
  written into a fresh folder, its entry point installed as a dist-info, and ``gaitlab run --optimizer
  hill`` runs with it end to end;
* the tutorials (docs/tutorials/*.md) run as a reader follows them, in one fresh folder: their
  ``<!-- file: PATH -->`` blocks written there, a ``pip install [-e] DIR`` line installed as a dist-info on
  the path, every ``gaitlab`` command of their shell blocks run (``python -m gaitlab``) and every python block
  executed, in page order;
* ``examples/quickstart.ipynb`` executes (where nbformat and nbclient are installed; CI installs them).

A block that cannot run here says why in an ``<!-- no-test: reason -->`` comment on the line above it.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import types
from pathlib import Path

import click
import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *TUTORIALS]
FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)\s*$")
MARKER = re.compile(r"^<!--\s*(no-test|file):\s*(.*?)\s*-->\s*$")


def blocks(page: Path) -> list[dict]:
    """The fenced blocks of ``page``: ``lang``, ``code``, ``line`` (1-based, of the opening fence) and the
    marker of the line above (``no_test``: the reason, ``file``: the path), if any."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m or not m.group(1):
            i += 1
            continue
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        prev = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        mark = MARKER.match(prev.strip())
        out.append({"lang": m.group(1), "code": "\n".join(lines[i + 1:j]), "line": i + 1,
                    "no_test": mark.group(2) if mark and mark.group(1) == "no-test" else None,
                    "file": mark.group(2) if mark and mark.group(1) == "file" else None})
        i = j + 1
    return out


def _id(page: Path) -> str:
    return str(page.relative_to(ROOT))


def test_no_test_markers_are_few_and_say_why():
    marked = [(p, b) for p in PAGES for b in blocks(p) if b["no_test"] is not None]
    assert all(b["no_test"] for _, b in marked), "a no-test marker without a reason"
    assert len(marked) <= 12, [f"{_id(p)}:{b['line']}" for p, b in marked]


@pytest.mark.parametrize("page", [p for p in PAGES if p not in TUTORIALS  # they run in test_tutorials_run
                                  and any(b["lang"] == "python" for b in blocks(p))], ids=_id)
def test_python_snippets_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    from gaitlab.api import hookimpl

    module = types.ModuleType(f"gaitlab_docs_snippets_{page.stem}")  # a real module: dataclasses look it up
    monkeypatch.setitem(sys.modules, module.__name__, module)
    namespace = module.__dict__
    namespace.update(OUT=tmp_path, hookimpl=hookimpl)
    ran = 0
    for b in blocks(page):
        if b["lang"] != "python" or b["no_test"] is not None or b["file"] is not None:
            continue
        try:
            exec(compile(b["code"], f"{_id(page)}:{b['line']}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{_id(page)}, the python block at line {b['line']}: {type(exc).__name__}: {exc}") from exc
        ran += 1
    assert ran or any(b["file"] for b in blocks(page))


def gaitlab_commands(code: str) -> list[list[str]]:
    """The ``gaitlab ...`` command lines of a shell block, as argument lists (after ``gaitlab``): comments
    dropped, continuation lines joined, ``&&`` / ``;`` chains split."""
    out = []
    text = code.replace("\\\n", " ")
    for line in text.splitlines():
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError:
            continue
        cmd: list[str] = []
        for t in tokens + ["&&"]:
            if t in ("&&", ";", "||", "|"):
                if cmd and cmd[0] == "gaitlab":
                    out.append(cmd[1:])
                cmd = []
            else:
                cmd.append(t)
    return out


def check_command(args: list[str]) -> None:
    """Parse ``gaitlab ARGS`` with the CLI's own parser (nothing runs); AssertionError saying what is wrong."""
    from gaitlab.cli import cli

    cmd, rest, path = cli, list(args), ["gaitlab"]
    while isinstance(cmd, click.Group) and rest and not rest[0].startswith("-"):
        sub = cmd.get_command(click.Context(cmd), rest[0])
        assert sub is not None, f"'{' '.join(path)}' has no command {rest[0]!r}"
        path.append(rest.pop(0))
        cmd = sub
    if isinstance(cmd, click.Group):
        return
    try:
        cmd.make_context(" ".join(path), rest)
    except click.BadParameter as exc:  # a placeholder path of the docs (runs/<run>/...) need not exist
        if "does not exist" not in str(exc.format_message()):
            raise AssertionError(f"{' '.join(path)}: {exc.format_message()}") from None
    except click.exceptions.Exit:
        pass
    except click.UsageError as exc:
        raise AssertionError(f"{' '.join(path)} {' '.join(rest)}: {exc.format_message()}") from None


@pytest.mark.parametrize("page", [p for p in PAGES if any(b["lang"] in ("bash", "sh") for b in blocks(p))], ids=_id)
def test_gaitlab_commands_in_shell_snippets_parse(page):
    n = 0
    for b in blocks(page):
        if b["lang"] not in ("bash", "sh") or b["no_test"] is not None:
            continue
        for args in gaitlab_commands(b["code"]):
            try:
                check_command(args)
            except AssertionError as exc:
                raise AssertionError(f"{_id(page)}, the block at line {b['line']}: {exc}") from None
            n += 1
    assert n or all(b["no_test"] is not None or "gaitlab" not in b["code"].split() for b in blocks(page))


def test_the_command_check_catches_a_wrong_option_and_command():
    check_command(["run", "--generations", "2", "--seed", "3"])
    check_command(["validate", "runs/<run>/best_gait.json", "--no-sweeps"])
    with pytest.raises(AssertionError, match="no command 'rnu'"):
        check_command(["rnu"])
    with pytest.raises(AssertionError, match="--generation"):
        check_command(["run", "--generation", "2"])


# ------------------------------------------------------------------------------------ the plugin guide
def install_in_place(pkg: Path) -> None:
    """What ``pip install -e PKG`` leaves on the path, without pip: a dist-info in ``pkg`` (to be put on the
    path) with the name, version and entry points of its ``pyproject.toml``."""
    tomllib = pytest.importorskip("tomllib", reason="Python 3.11's tomllib reads the package's pyproject.toml")

    project = tomllib.loads((pkg / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    dist = pkg / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir(exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    eps = "".join(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items())
                  for group, entries in project.get("entry-points", {}).items())
    (dist / "entry_points.txt").write_text(eps)


@pytest.mark.slow
def test_the_plugin_guides_optimizer_package_runs_end_to_end(tmp_path):
    pytest.importorskip("tomllib", reason="Python 3.11's tomllib reads the guide's pyproject.toml")
    files = {b["file"]: b["code"] for b in blocks(ROOT / "docs" / "plugins.md") if b["file"]}
    assert {"pyproject.toml", "my_hill/plugin.py", "my_hill/hill.py"} <= set(files)
    pkg = tmp_path / "my-hill"
    for rel, code in files.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(code + "\n", encoding="utf-8")
    (pkg / "my_hill" / "__init__.py").touch()
    install_in_place(pkg)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pkg), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop("GAITLAB_LOAD_PLUGINS", None)
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--optimizer", "hill", "--optimizer-opt", "sigma=0.05",
                          "--generations", "3", "--pop-size", "4", "--duration", "0.3", "--executor", "serial",
                          "--no-report", "--quiet", "--out", str(out)],
                         env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    import json

    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["optimizer"] == "hill" and cfg["optimizer_config"] == {"sigma": 0.05, "pop_size": 4}
    metrics = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(metrics) == 3
    # a bad option of the plugin's Config is the one-line error the guide promises (exit 2)
    res = subprocess.run([sys.executable, "-m", "gaitlab", "run", "--optimizer", "hill", "--optimizer-opt", "sigma=2",
                          "--generations", "1", "--out", str(tmp_path / "bad")], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "sigma must be in (0, 1]" in res.stderr and res.stderr.count("\n") == 1, res.stderr


# ------------------------------------------------------------------------------------------ the notebook
def test_the_quickstart_notebook_executes(tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (CI installs it: .ci/run)")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (CI installs it: .ci/run)")
    pytest.importorskip("ipykernel", reason="ipykernel is not installed (CI installs it: .ci/run)")
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([old] if old else []))
    try:
        nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("best" in "".join(o.get("text", "")) for o in outputs)


# ------------------------------------------------------------------------------------------ the tutorials
def shell_steps(code: str) -> list[tuple[str, list[str]]]:
    """The steps of a shell block a tutorial runner takes: ``("gaitlab", args)`` and ``("pip", [DIR])`` for a
    ``pip install [-e] DIR`` line; any other command fails the tutorial (it could not be run as written)."""
    steps = []
    for line in code.replace("\\\n", " ").splitlines():
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError:
            continue
        if tokens[:2] == ["pip", "install"]:
            dirs = [t for t in tokens[2:] if not t.startswith("-")]
            steps += [("pip", [d]) for d in dirs]
        elif tokens:
            assert tokens[0] == "gaitlab", f"a tutorial's shell line the runner cannot run as written: {line!r}"
            steps += [("gaitlab", args) for args in gaitlab_commands(line)]
    return steps


def test_shell_steps_finds_pip_installs_and_gaitlab_commands():
    assert shell_steps("pip install -e pkg\ngaitlab run --generations 2 \\\n  --duration 1  # small\n# a comment") == [
        ("pip", ["pkg"]), ("gaitlab", ["run", "--generations", "2", "--duration", "1"])]
    with pytest.raises(AssertionError, match="cannot run as written"):
        shell_steps("ls runs")


def test_every_tutorial_is_in_the_site_navigation():
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    assert len(TUTORIALS) >= 4
    for page in TUTORIALS:
        assert f"tutorials/{page.name}" in nav, page.name


@pytest.mark.slow
@pytest.mark.parametrize("page", TUTORIALS, ids=_id)
def test_tutorials_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    paths = [str(ROOT)]
    env = {**os.environ}
    env.pop("GAITLAB_LOAD_PLUGINS", None)
    module = types.ModuleType(f"gaitlab_tutorial_{page.stem.replace('-', '_')}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    namespace = module.__dict__
    steps = 0
    for b in blocks(page):
        where = f"{_id(page)}, the block at line {b['line']}"
        if b["no_test"] is not None:
            continue
        if b["file"] is not None:
            (tmp_path / b["file"]).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / b["file"]).write_text(b["code"] + "\n", encoding="utf-8")
        elif b["lang"] == "python":
            try:
                exec(compile(b["code"], f"{_id(page)}:{b['line']}", "exec"), namespace)
            except Exception as exc:
                raise AssertionError(f"{where}: {type(exc).__name__}: {exc}") from exc
            steps += 1
        elif b["lang"] in ("bash", "sh"):
            for kind, args in shell_steps(b["code"]):
                if kind == "pip":
                    pkg = tmp_path / args[0]
                    install_in_place(pkg)
                    paths.insert(0, str(pkg))
                    monkeypatch.syspath_prepend(str(pkg))
                    continue
                env["PYTHONPATH"] = os.pathsep.join(paths + [os.environ.get("PYTHONPATH", "")])
                res = subprocess.run([sys.executable, "-m", "gaitlab", *args], env=env, cwd=tmp_path,
                                     capture_output=True, text=True, timeout=300)
                assert res.returncode == 0, f"{where}: gaitlab {' '.join(args)}: {res.stderr[-1500:]}"
                steps += 1
    assert steps >= 3
