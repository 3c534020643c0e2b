"""Sphinx configuration of the newtonform documentation site.

Build it (the ``docs`` extra) with warnings as errors::

    .venv/bin/sphinx-build -W -b html docs docs/_build/html

The Markdown pages of ``docs/`` are the user guide (MyST), ``api/index.rst`` the reference
(autosummary + numpydoc) and ``examples/gallery/`` the example gallery (sphinx-gallery),
whose scripts run during the build.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

import matplotlib
import numba

matplotlib.use("Agg")

import newtonform  # noqa: E402

HERE = Path(__file__).resolve().parent
SRC = Path(newtonform.__file__).parent

project = "newtonform"
author = "the newtonform developers"
copyright = "the newtonform developers"
release = newtonform.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_templates", "**.ipynb_checkpoints", "sg_execution_times.rst"]
templates_path = ["_templates"]


# -- the user guide (MyST Markdown) ------------------------------------------------
# anchors for headings, so that links like equations.md#decisions-where-the-paper-is-silent
# (written for GitHub's renderer) resolve on the site too
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# -- the API reference (autosummary + numpydoc) -------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = False  # a module's page lists what its __all__ lists
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types and shapes
numpydoc_show_class_members = False  # autosummary's class template lists them
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False


def _first_line(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().split("\n\n")[0].replace("\n", " ")


def _public_all(modname: str) -> list[str]:
    return list(getattr(importlib.import_module(modname), "__all__", []))


def _home(modname: str, name: str) -> str:
    """Where ``name`` (defined in ``modname``) is documented: the outermost subpackage that exports it.

    A package's page documents the names of its ``__all__`` (the import path users
    write, ``newtonform.laws.NewtonPairwise``); its submodules' pages leave them out.
    """
    parts = modname.split(".")
    for k in range(2, len(parts) + 1):
        candidate = ".".join(parts[:k])
        if name in _public_all(candidate):
            return candidate
    return modname


def _exclusions() -> dict[str, str]:
    """``{submodule: "a, b"}``: the names each submodule leaves to its package's page."""
    out = {}
    for pkg in sorted(f"newtonform.{p.name}" for p in SRC.iterdir() if (p / "__init__.py").is_file()):
        if pkg.endswith(".cli"):
            continue
        exported = set(_public_all(pkg))
        package = importlib.import_module(pkg)
        for info in pkgutil.iter_modules(package.__path__):
            sub = f"{pkg}.{info.name}"
            module = importlib.import_module(sub)
            same = [
                n
                for n in getattr(module, "__all__", [])
                if n in exported and getattr(package, n, None) is getattr(module, n)
            ]
            if same:
                out[sub] = ", ".join(sorted(same))
    return out


def _namespace_table() -> str:
    """The names of ``newtonform.__all__``, each linked to the page that documents it."""
    rows = []
    for name in sorted(newtonform.__all__, key=str.lower):
        obj = getattr(newtonform, name)
        if inspect.isclass(obj):
            ref, what = f":class:`~{_home(obj.__module__, name)}.{name}`", _first_line(obj)
        elif inspect.isfunction(obj):
            ref, what = f":func:`~{_home(obj.__module__, name)}.{name}`", _first_line(obj)
        else:  # data: registries and constants, linked where their module documents them
            homes = [m for m in _MODULES if name in _public_all(m) and getattr(sys.modules[m], name) is obj]
            ref = f":data:`~{homes[0]}.{name}`" if homes else f"``{name}``"
            if type(obj).__module__ != "builtins":
                what = _first_line(type(obj))
            elif len(repr(obj)) <= 80:
                what = f"``{obj!r}``"
            else:
                what = f"a ``{type(obj).__name__}``"
        rows.append(f"   * - {ref}\n     - {what}")
    return ".. list-table::\n   :widths: 30 70\n\n" + "\n".join(rows) + "\n"


_MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages([str(SRC)], prefix="newtonform.")
    if not any(p.startswith("_") for p in m.name.split(".")) and ".cli" not in m.name
)
for _m in _MODULES:
    importlib.import_module(_m)
autosummary_context = {"exclude_members": _exclusions()}
_NAMESPACE = HERE / "api" / "generated" / "namespace.inc"
_NAMESPACE.parent.mkdir(parents=True, exist_ok=True)
if not _NAMESPACE.exists() or _NAMESPACE.read_text(encoding="utf-8") != _namespace_table():
    _NAMESPACE.write_text(_namespace_table(), encoding="utf-8")

# -- the example gallery (sphinx-gallery) -------------------------------------------
# The examples run in this process. Their formations are small (4 to 8 robots), and
# there numba's parallel kernels spend more on waking threads than on the work: on a
# busy 2-core machine the safety example's run took 11.7 times as long with 2 threads
# as with 1. One thread keeps the build's time independent of the machine's load.
numba.set_num_threads(1)
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every plot_*.py runs during the build
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "show_memory": False,
    "abort_on_example_error": True,
    "run_stale_examples": True,  # every build runs every example, so the gallery shows what the code does now
}

# -- HTML --------------------------------------------------------------------------
html_theme = "furo"
html_title = f"newtonform {release}"
html_static_path: list[str] = []
