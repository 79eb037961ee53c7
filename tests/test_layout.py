"""The package's shape: one namespace, and the mathematics never imports the G-code side.

Checked from the source with the AST (every ``import`` and ``from ... import``, relative
ones resolved against the module's own package), and from a fresh interpreter outside
the repository, where only the installed distribution is visible.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.repo import REPO

#: folder on disk -> the package it is installed as (pyproject.toml, package-dir)
PACKAGES = {"planner": "jerkpost.planner", "postproc": "jerkpost.postproc", "jerkpost": "jerkpost"}


def _modules(folder: str):
    """(module name, path) of every module in ``folder``, named as installed."""
    root = REPO / folder
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = [PACKAGES[folder], *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def imported_modules(module: str, path: Path) -> set[str]:
    """Every module that ``path`` (the module ``module``) imports, absolute names."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.add(target)
            # ``from pkg import sub`` may import a sub-module
            out.update(f"{target}.{alias.name}" for alias in node.names)
    return out


def test_resolver_sees_relative_and_absolute_imports(tmp_path):
    """The checker itself: a relative import two levels up and an absolute one are both
    resolved to the module they name (else the tests below could pass vacuously)."""
    p = tmp_path / "m.py"
    p.write_text("from ...postproc.cli import main\nimport jerkpost.postproc.api\nfrom . import x\n")
    got = imported_modules("jerkpost.planner.robust.m", p)
    assert "jerkpost.postproc.cli" in got and "jerkpost.postproc.api" in got
    assert "jerkpost.planner.robust.x" in got


@pytest.mark.parametrize("module,path", list(_modules("planner")), ids=lambda x: str(x))
def test_planner_never_imports_postproc(module, path):
    # ``import jerkpost`` counts too: the namespace's __init__ loads the G-code side
    bad = sorted(m for m in imported_modules(module, path)
                 if m == "jerkpost" or m.startswith("jerkpost.postproc") or m.split(".")[0] == "postproc")
    assert not bad, f"{path.relative_to(REPO)} imports {bad}: the mathematics must not depend on the G-code side"


@pytest.mark.parametrize("folder", ["planner", "postproc", "jerkpost"])
def test_no_module_imports_a_bare_top_level_package(folder):
    """Inside the distribution every import goes through ``jerkpost``: a bare ``planner``
    or ``postproc`` would only work from a checkout, never when installed."""
    bad = []
    for module, path in _modules(folder):
        for m in imported_modules(module, path):
            if m.split(".")[0] in ("planner", "postproc"):
                bad.append(f"{path.relative_to(REPO)}: {m}")
    assert not bad, bad


def _fresh_python(code: str, tmp_path) -> subprocess.CompletedProcess:
    """``code`` in a new interpreter that sees only what is installed: isolated mode
    (-I: neither the current folder nor PYTHONPATH on sys.path), run from an empty
    folder."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, "-I", "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("name", ["planner", "postproc"])
def test_installed_distribution_has_no_bare_top_level_package(name, tmp_path):
    r = _fresh_python(f"import importlib.util, sys; sys.exit(importlib.util.find_spec({name!r}) is not None)", tmp_path)
    assert r.returncode == 0, f"a top-level {name!r} package is importable: {r.stderr}"


def test_documented_library_call_imports(tmp_path):
    r = _fresh_python("from jerkpost import retime, AxisLimits; import jerkpost.planner, jerkpost.postproc.cli; "
                      "print(retime.__module__)", tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "jerkpost.postproc.api"
