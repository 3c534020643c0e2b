"""The documentation site builds with warnings as errors, with its API pages and its gallery.

The build is the README's command (``sphinx-build -W -b html docs docs/_build/html``)
run once, into a temporary folder; the other tests read what it wrote. The gallery's
examples (``examples/gallery/plot_*.py``) run during that build. Skipped without the
``docs`` extra.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import newtonform

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
GALLERY = ROOT / "examples" / "gallery"
PNG = b"\x89PNG\r\n\x1a\n"


def readme_build_command() -> list[str]:
    """The one ``sphinx-build`` command of README.md, split into arguments."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = [ln for b in re.findall(r"```bash\n(.*?)```", text, re.S) for ln in b.splitlines()]
    found = [re.sub(r"(^|\s)#.*$", "", ln).strip() for ln in lines if "sphinx-build" in ln]
    assert len(found) == 1, f"README.md should show one sphinx-build command, found {found}"
    return shlex.split(found[0])


def public_modules() -> list[str]:
    """Every public module of the package (no ``_`` in its name), the command line excepted."""
    src = Path(newtonform.__file__).parent
    return sorted(
        m.name
        for m in pkgutil.walk_packages([str(src)], prefix="newtonform.")
        if not any(p.startswith("_") for p in m.name.split(".")) and not m.name.startswith("newtonform.cli")
    )


def test_readme_command_builds_the_site_with_warnings_as_errors():
    cmd = readme_build_command()
    assert Path(cmd[0]).name == "sphinx-build" and "-W" in cmd
    assert cmd[-2:] == ["docs", "docs/_build/html"]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    for name in ("sphinx", "numpydoc", "sphinx_gallery", "myst_parser", "furo"):
        pytest.importorskip(name)
    out = tmp_path_factory.mktemp("site") / "html"
    cmd = readme_build_command()
    # the README's command with this interpreter's Sphinx and the output in the temporary folder
    args = [sys.executable, "-m", "sphinx", *cmd[1:-2], str(DOCS), str(out)]
    r = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=900, check=False)
    assert r.returncode == 0, f"{shlex.join(args)}\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    return out


@pytest.mark.slow
def test_user_guide_pages_are_built(site):
    for page in sorted(DOCS.glob("*.md")):
        assert (site / f"{page.stem}.html").is_file(), f"docs/{page.name} has no page"
    text = (site / "paper-reading.html").read_text(encoding="utf-8")
    for k in range(1, 6):
        assert f'id="section-{k}"' in text, f"paper-reading.html lost its anchor section-{k}"


@pytest.mark.slow
def test_every_public_module_has_an_api_page_with_its_names(site):
    api = site / "api" / "generated"
    missing = [m for m in public_modules() if not (api / f"{m}.html").is_file()]
    assert not missing, f"no API page (list the module in docs/api/index.rst): {missing}"
    text = (api / "newtonform.formation.html").read_text(encoding="utf-8")
    assert 'id="newtonform.formation.Formation.from_points"' in text
    assert "Parameters" in text  # numpydoc rendered the sections
    index = (site / "api" / "index.html").read_text(encoding="utf-8")
    for name in newtonform.__all__:  # the namespace table lists every top-level name
        assert re.search(rf">{name}(\(\))?<", index), f"newtonform.{name} is missing from the API index"
        if callable(getattr(newtonform, name)):  # and links each class and function to its page
            link = rf'href="generated/newtonform\.[\w.]+\.html#newtonform\.[\w.]+\.{name}"'
            assert re.search(link, index), f"newtonform.{name} has no link to its API page"


@pytest.mark.slow
def test_every_gallery_example_ran_and_drew_its_figures(site):
    examples = sorted(GALLERY.glob("plot_*.py"))
    assert len(examples) >= 4
    for ex in examples:
        page = site / "auto_examples" / f"{ex.stem}.html"
        assert page.is_file(), f"{ex.name} has no gallery page"
        figures = sorted((site / "_images").glob(f"sphx_glr_{ex.stem}_[0-9][0-9][0-9].png"))
        assert figures, f"{ex.name} drew no figure"
        for fig in figures:
            data = fig.read_bytes()
            assert data.startswith(PNG) and len(data) > 10_000, f"{fig.name} is not a drawn figure"
    # what an example printed is on its page: the paper's triangle converges with both rules
    text = (site / "auto_examples" / "plot_1_paper_triangle.html").read_text(encoding="utf-8")
    assert text.count("converged: the max pair error stayed below") == 2


def _documented_objects():
    """(qualified name, object) of every public class, method and function, once each."""
    seen = set()
    for modname in ["newtonform", *public_modules()]:
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            found = [(f"{modname}.{name}", obj)] if inspect.isclass(obj) or inspect.isfunction(obj) else []
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    member = getattr(member, "fget", None) or getattr(member, "__func__", member)
                    if inspect.isfunction(member) and not attr.startswith("_"):
                        found.append((f"{modname}.{name}.{attr}", member))
            for qualname, o in found:
                if id(o) not in seen and o.__doc__:
                    seen.add(id(o))
                    yield qualname, o


def test_numpydoc_reads_every_parameter_as_a_parameter():
    # prose left at the indentation of the parameters is read as more parameters (and
    # drawn as such) without any warning, so -W alone does not catch it
    docscrape = pytest.importorskip("numpydoc.docscrape")
    name = re.compile(r"^(\*{0,2}[A-Za-z_]\w*)(, \*{0,2}[A-Za-z_]\w*)*$")
    bad = []
    for qualname, obj in _documented_objects():
        doc = docscrape.NumpyDocString(inspect.getdoc(obj))
        for section in ("Parameters", "Other Parameters", "Attributes"):
            bad += [f"{qualname}: {p.name!r}" for p in doc[section] if not name.match(p.name.strip())]
    assert not bad, "not parameter names (move prose into Notes):\n" + "\n".join(bad)


def test_paper_reading_citations_name_existing_sections():
    anchors = set(re.findall(r"^\(section-(\d+)\)=$", (DOCS / "paper-reading.md").read_text(), re.M))
    assert anchors == {"1", "2", "3", "4", "5"}
    files = [ROOT / "README.md", *DOCS.glob("*.md"), *(ROOT / "src").rglob("*.py"), *ROOT.glob("tests/*.py")]
    files += list((ROOT / "examples").rglob("*.py"))
    old = "NOTES" + ".md"  # the reading notes the repository never held, now docs/paper-reading.md
    cited = 0
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert old not in text, f"{path.relative_to(ROOT)} cites {old}; cite docs/paper-reading.md"
        for m in re.finditer(r"paper-reading\.md,? sections? (\d+)(?: and (\d+))?", text):
            cited += 1
            for k in filter(None, m.groups()):
                assert k in anchors, f"{path.relative_to(ROOT)} cites section {k} of docs/paper-reading.md"
    assert cited >= 10
