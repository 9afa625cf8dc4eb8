"""Guard rails of the layout: module size, import cycles, imports through deprecated shims.

The import graph holds *every* import statement of a module: module level, inside functions
(a lazy import is still a dependency) and under ``TYPE_CHECKING`` (a type-only dependency is
one too), so a cycle cannot hide behind a function-local import.
"""

from __future__ import annotations

import ast
import importlib
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "ccbf_manip"
MAX_LINES = 600
# compatibility modules: they re-export names from their new home and warn on import
SHIMS = {"ccbf_manip.bench_scale", "ccbf_manip.controller", "ccbf_manip.distance"}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        parts = path.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imported(name: str, path: Path, known: set[str]) -> list[tuple[str, int]]:
    """Package modules imported anywhere in the module (with the line of each import).

    ``from a.b import c`` depends on ``a.b.c`` when that is a module (``from . import x``), and
    on ``a.b`` otherwise.
    """
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known]
            targets = subs if len(subs) == len(node.names) else [mod, *subs]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        found += [(t, node.lineno) for t in targets if t in known and t != name]
    return found


def _graph() -> dict[str, set[str]]:
    """Module -> the package modules its import statements run (a.b.c runs a.b's ``__init__`` too).

    A module's own parent packages are left out: they are being imported already when it runs
    (a submodule naming its own package, as ``from .. import x`` does, is not an edge back).
    """
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for n, p in mods.items():
        deps: set[str] = set()
        for target, _ in _imported(n, p, set(mods)):
            parts = target.split(".")
            deps |= {".".join(parts[:k]) for k in range(1, len(parts) + 1)}
        graph[n] = {m for m in deps if m in mods and m != n and not n.startswith(m + ".")}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_no_module_over_600_lines():
    long = {n: len(p.read_text().splitlines()) for n, p in _modules().items()}
    assert not {n: k for n, k in long.items() if k > MAX_LINES}


def test_no_import_cycle_even_through_function_local_imports():
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_cycle_finder_sees_function_local_and_type_checking_imports(tmp_path):
    """The checker itself: a cycle closed by a lazy import or a TYPE_CHECKING import is found."""
    pkg = tmp_path / "ccbf_manip"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import f\n")
    (pkg / "b.py").write_text("def f():\n    from .a import g\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import g\n")
    mods = {"ccbf_manip": pkg / "__init__.py", **{f"ccbf_manip.{m}": pkg / f"{m}.py" for m in "abc"}}
    graph = {n: {m for m, _ in _imported(n, p, set(mods))} for n, p in mods.items()}
    assert graph["ccbf_manip.c"] == {"ccbf_manip.a"}
    assert _cycle(graph) == ["ccbf_manip.a", "ccbf_manip.b", "ccbf_manip.a"]


def test_no_internal_import_through_a_shim():
    """The package, its examples and its tests import names from their canonical modules."""
    mods = _modules()
    known = set(mods)
    files = {n: p for n, p in mods.items() if n not in SHIMS}
    for sub in ("examples", "tests"):
        files |= {str(p.relative_to(ROOT)): p for p in (ROOT / sub).rglob("*.py")}
    bad = []
    for n, p in files.items():
        if p == Path(__file__).resolve():
            continue  # this file imports the shims on purpose, to check that they warn
        for target, line in _imported(n if n in mods else "tests.x", p, known):
            if target in SHIMS:
                bad.append(f"{p.relative_to(ROOT)}:{line} imports {target}")
    assert not bad, "\n".join(bad)


def test_shims_are_only_re_exports():
    """A shim defines nothing of its own (a definition there would have no canonical home)."""
    for name in SHIMS:
        tree = ast.parse(_modules()[name].read_text())
        assert not [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))], name


@pytest.mark.parametrize(
    ("shim", "names", "new"),
    [
        ("ccbf_manip.controller", ["CCBFController", "FilterInfo", "LinearAlpha"], "ccbf_manip.control"),
        ("ccbf_manip.distance", ["DistanceField", "CustomTerm", "softmin"], "ccbf_manip.field"),
        ("ccbf_manip.bench_scale", ["make_obstacle_setup", "run_obstacles"], "ccbf_manip.bench.scale"),
    ],
)
def test_shim_warns_and_still_works(shim, names, new):
    sys.modules.pop(shim, None)
    with pytest.warns(DeprecationWarning, match=new.replace(".", r"\.")):
        mod = importlib.import_module(shim)
    home = importlib.import_module("ccbf_manip" if shim != "ccbf_manip.bench_scale" else new)
    for n in names:
        assert getattr(mod, n) is getattr(home, n)


def test_old_recording_window_name_warns():
    import ccbf_manip.viewer as viewer
    from ccbf_manip.viewer.recording import RecordingWindow

    with pytest.warns(DeprecationWarning, match=r"ccbf_manip\.viewer\.recording\.RecordingWindow"):
        assert viewer._RecordingWindow is RecordingWindow
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="no_such_name"):
            viewer.no_such_name


def test_top_level_exports():
    import ccbf_manip as cm
    from ccbf_manip.control.policies import AutoCirculation
    from ccbf_manip.exceptions import CCBFError, ConfigurationError, PerformanceWarning
    from ccbf_manip.terms.term import Term

    assert (cm.Term, cm.CCBFError, cm.ConfigurationError) == (Term, CCBFError, ConfigurationError)
    assert (cm.AutoCirculation, cm.PerformanceWarning) == (AutoCirculation, PerformanceWarning)
    assert {"Term", "CCBFError", "ConfigurationError", "AutoCirculation", "PerformanceWarning"} <= set(cm.__all__)
    assert all(hasattr(cm, n) for n in cm.__all__ if n != "Viewer")
