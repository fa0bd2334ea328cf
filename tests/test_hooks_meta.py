"""Every hook spec has its own test module and its own section in docs/plugins.md."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from missionsim import hookspecs, plugins

ROOT = Path(__file__).resolve().parents[1]


def hook_names() -> list[str]:
    return sorted(name for name, obj in vars(hookspecs).items()
                  if callable(obj) and hasattr(obj, f"{hookspecs.PROJECT}_spec"))


def test_the_specs_are_found():
    names = hook_names()
    assert len(names) == 9
    assert set(plugins.OBSERVER_HOOKS) <= set(names)
    assert {hook for hook, _ in plugins.KINDS.values()} <= set(names)


@pytest.mark.parametrize("hook", hook_names())
def test_every_hook_has_a_test_module(hook):
    module = ROOT / "tests" / f"test_hook_{hook.removeprefix('missionsim_')}.py"
    assert module.is_file(), f"{hook} has no test module {module.name}"
    assert hook in module.read_text(), f"{module.name} does not name {hook}"


@pytest.mark.parametrize("hook", hook_names())
def test_every_hook_has_a_documentation_section(hook):
    docs = (ROOT / "docs" / "plugins.md").read_text()
    headings = re.findall(r"^#{2,4} .*$", docs, flags=re.M)
    assert any(f"`{hook}`" in h for h in headings), f"docs/plugins.md has no section on {hook}"


@pytest.mark.parametrize("hook", hook_names())
def test_every_hook_spec_says_what_it_receives_and_returns(hook):
    doc = getattr(hookspecs, hook).__doc__ or ""
    assert "Return" in doc or "register(" in doc, hook
