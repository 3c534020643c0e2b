"""The quick subset (``python -m pytest -m "not slow"``) still imports every module of the package.

Read from the files, not from a list: every ``.py`` file under ``src/newtonform`` is a
module, and a module is covered when a test file with at least one test not marked
``slow`` imports it (at module level, in a helper or fixture, or in a quick test; an
import inside a slow test does not count), directly or through what it imports: the
module-level imports of a covered module (``import a.b`` also runs ``a/__init__.py``),
and its imports inside functions of private modules (a ``_`` name) or of modules of its
own package (the parts it loads when first used). The command line loads its subcommand
modules (``newtonform.cli.COMMAND_MODULES``) by name, a package's lazy attributes name
their modules as ``".module"`` strings, and ``newtonform.__main__`` is
covered by a quick test that starts ``python -m newtonform``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "newtonform"
TESTS = ROOT / "tests"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _with_parents(name: str) -> set[str]:
    parts = name.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts) + 1)} & set(MODULES)


def _targets(node: ast.AST, package: str) -> set[str]:
    """The package's modules an ``import`` statement loads (with their parent packages)."""
    out: set[str] = set()
    if isinstance(node, ast.Import):
        for a in node.names:
            out |= _with_parents(a.name)
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        out |= _with_parents(target)
        out |= {f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES}
    return out


def _package(name: str) -> str:
    return name if MODULES[name].name == "__init__.py" else name.rpartition(".")[0]


def _loads(name: str) -> set[str]:
    """What module ``name`` loads: its module-level imports, and its private or same-package
    imports inside functions and classes."""
    package = _package(name)
    out: set[str] = set()
    todo = [(n, False) for n in ast.parse(MODULES[name].read_text(encoding="utf-8")).body]
    while todo:
        node, inside = todo.pop()
        for target in _targets(node, package):
            own = target.startswith(package + ".") or target == package
            if not inside or own or any(p.startswith("_") for p in target.split(".")):
                out.add(target)
        if isinstance(node, ast.Assign) and "COMMAND_MODULES" in [getattr(t, "id", "") for t in node.targets]:
            out |= {f"{package}.{c}" for c in ast.literal_eval(node.value)}  # importlib, by name
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("."):
            if f"{package}{node.value}" in MODULES:  # a lazy attribute table: {"name": ".module"}
                out.add(f"{package}{node.value}")
        inner = inside or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
        todo.extend((c, inner) for c in ast.iter_child_nodes(node))
    return out


def _is_slow(decorators) -> bool:
    """A ``@pytest.mark.slow`` decorator (a parameter marked slow leaves the others quick)."""
    return any(ast.unparse(d).endswith("mark.slow") for d in decorators)


def _quick_imports(path: Path) -> set[str]:
    """The package's modules a test file imports outside its slow tests (empty if all are slow)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    file_slow = any(
        isinstance(n, ast.Assign)
        and any(getattr(t, "id", None) == "pytestmark" for t in n.targets)
        and "slow" in ast.unparse(n.value)
        for n in tree.body
    )
    out: set[str] = set()
    n_quick = 0
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and node.name.lower().startswith("test"):
            if _is_slow(node.decorator_list):
                continue
            n_quick += isinstance(node, ast.FunctionDef)
        out |= _targets(node, "")
        if isinstance(node, ast.Constant) and node.value == "newtonform":
            out.add("newtonform.__main__")  # ["python", "-m", "newtonform", ...]
        todo.extend(ast.iter_child_nodes(node))
    return set() if file_slow or not n_quick else out


def test_the_module_list_comes_from_the_source_tree():
    assert "newtonform" in MODULES and "newtonform.cli" in MODULES and "newtonform.__main__" in MODULES
    assert len(MODULES) == len(list(SRC.rglob("*.py")))


def test_every_module_is_imported_by_a_quick_test():
    covered: set[str] = set()
    for path in sorted(TESTS.glob("test_*.py")):
        covered |= _quick_imports(path)
    todo = list(covered)
    while todo:  # what the imported modules import when they load
        for m in _loads(todo.pop()) - covered:
            covered.add(m)
            todo.append(m)
    missing = sorted(set(MODULES) - covered)
    assert not missing, f"no test outside the slow ones imports: {missing}"


def test_an_import_inside_a_slow_test_does_not_count(tmp_path):
    slow = tmp_path / "test_slow.py"
    slow.write_text(
        "import pytest\n\n@pytest.mark.slow\ndef test_a():\n    from newtonform import alignment\n\n"
        "def test_b():\n    from newtonform.io import write_json\n"
    )
    got = _quick_imports(slow)
    assert "newtonform.io" in got and "newtonform" in got
    assert "newtonform.alignment" not in got
    slow.write_text(
        "import pytest\nimport newtonform.io\n\npytestmark = pytest.mark.slow\n\ndef test_c():\n    pass\n"
    )
    assert _quick_imports(slow) == set()
