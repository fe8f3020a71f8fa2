"""Meta-test: every hookspec of gaitlab/core/hookspecs.py has a section in docs/plugins.md and is
exercised by some test (its name appears in a test file other than this one)."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

from gaitlab.api import hookspecs

ROOT = Path(__file__).resolve().parent.parent
HOOKS = sorted(n for n, f in inspect.getmembers(hookspecs, inspect.isfunction) if n.startswith("gaitlab_"))


def test_there_are_hooks():
    assert {"gaitlab_register_backends", "gaitlab_register_commands", "gaitlab_run_finished"} <= set(HOOKS)


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_is_documented_in_plugins_md(hook):
    docs = (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")
    assert re.search(rf"^#+ .*`{hook}`", docs, re.M), f"docs/plugins.md has no section heading naming {hook}"
    assert re.search(rf"def {hook}\(", docs), f"docs/plugins.md has no example implementing {hook}"


@pytest.mark.parametrize("hook", HOOKS)
def test_hook_is_exercised_by_a_test(hook):
    me = Path(__file__).resolve()
    users = [p.name for p in sorted((ROOT / "tests").rglob("*.py"))
             if p.resolve() != me and re.search(rf"\b{hook}\b", p.read_text(encoding="utf-8"))]
    assert users, f"no test under tests/ mentions {hook}"
