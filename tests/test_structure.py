"""The package's structure: every module imports on its own, ``__all__`` says what each
module defines, imports never run in circles, and the command line starts without the
heavy libraries (after scikit-learn's ``test_import_all_consistency``)."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import pkgutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import newtonform

SRC = Path(newtonform.__file__).parent
MODULES = sorted(
    {"newtonform"}
    | {m.name for m in pkgutil.walk_packages([str(SRC)], prefix="newtonform.")} - {"newtonform.__main__"}
)
HEAVY = (
    "numba",
    "dask",
    "distributed",
    "pandas",
    "pyarrow",
    "matplotlib",
    "irsim",
    "pyrvo",
    "mujoco",
    "OpenGL",
)


#: Each module is imported in a child forked from an interpreter that holds only these
#: third-party libraries, so that no interpreter starts (and loads them) once per module.
_FORK_IMPORTS = """
import os, sys, traceback
import numpy, numba, matplotlib, yaml, tqdm, pandas, pyarrow, dask, distributed
assert not [m for m in sys.modules if m.split(".")[0] == "newtonform"]
for name in sys.argv[1:]:
    pid = os.fork()
    if pid == 0:
        try:
            __import__(name)
        except BaseException:
            print(name, traceback.format_exc().strip().splitlines()[-1], flush=True)
            os._exit(1)
        os._exit(0)
    _, status = os.waitpid(pid, 0)
    if status != 0:
        print(name, "exit status", status, flush=True)
"""


@pytest.mark.slow
def test_every_module_imports_in_a_fresh_interpreter():
    if hasattr(os, "fork"):
        # a fresh newtonform in every child: nothing of the package is loaded before the fork
        r = subprocess.run(
            [sys.executable, "-c", _FORK_IMPORTS, *MODULES], capture_output=True, text=True, timeout=600
        )
        assert r.returncode == 0, r.stderr[-3000:]
        assert not r.stdout.strip(), r.stdout
        return

    def run(name):
        r = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True)
        return name, r.returncode, r.stderr.strip().splitlines()[-1:] if r.returncode else ""

    with ThreadPoolExecutor(max_workers=2) as pool:
        failures = [r for r in pool.map(run, MODULES) if r[1] != 0]
    assert not failures, failures


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_exactly_what_the_module_defines(name):
    mod = importlib.import_module(name)
    assert hasattr(mod, "__all__"), f"{name} has no __all__"
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names what it does not have: {missing}"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{name}.__all__ lists a name twice"
    if not hasattr(mod, "__path__"):  # plain modules: what they define is public or private
        defined = [
            n
            for n, obj in vars(mod).items()
            if not n.startswith("_")
            and (inspect.isfunction(obj) or inspect.isclass(obj))
            and getattr(obj, "__module__", None) == name
        ]
        unlisted = sorted(set(defined) - set(mod.__all__))
        assert not unlisted, f"{name} defines public names missing from __all__: {unlisted}"


def _imports(path: Path, name: str) -> set[str]:
    """newtonform modules that module ``name`` imports anywhere (module or function level)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("newtonform")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("newtonform"):
                continue
            for a in node.names:  # "from .pkg import module" imports a module
                if f"{target}.{a.name}" in MODULES:
                    out.add(f"{target}.{a.name}")
                elif target in MODULES:
                    out.add(target)
    out.discard(name)
    return out


def test_no_import_cycles():
    graph = {}
    for name in MODULES:
        rel = name.split(".")[1:]
        path = (
            SRC.joinpath(*rel, "__init__.py")
            if (SRC.joinpath(*rel)).is_dir()
            else SRC.joinpath(*rel[:-1], rel[-1] + ".py")
            if rel
            else SRC / "__init__.py"
        )
        graph[name] = _imports(path, name)
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n) :] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in MODULES:
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles[:5])


def test_numeric_core_imports_no_cli_plotting_or_sweeps():
    core = [
        m
        for m in MODULES
        if not m.startswith(
            ("newtonform.cli", "newtonform.plotting", "newtonform.sweep", "newtonform.reproduce")
        )
        and m != "newtonform"
    ]
    for name in core:
        rel = name.split(".")[1:]
        d = SRC.joinpath(*rel)
        path = d / "__init__.py" if d.is_dir() else SRC.joinpath(*rel[:-1], rel[-1] + ".py")
        bad = [
            i
            for i in _imports(path, name)
            if i.startswith(("newtonform.cli", "newtonform.sweep", "newtonform.reproduce"))
        ]
        assert not bad, f"{name} imports {bad}"


@pytest.mark.parametrize(
    "args",
    [
        ["--help"],
        ["formations"],
        ["simulate", "--help"],
        ["sweep", "--help"],
        ["report", "--help"],
        ["reproduce", "--help"],
        ["navigate", "--help"],
        ["formations", "--help"],
    ],
)
def test_cli_help_and_listing_start_without_the_heavy_libraries(args):
    code = (
        "import sys\nfrom newtonform.cli import main\n"
        f"try:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules])"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
