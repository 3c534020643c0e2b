"""Every shell command shown in the README and docs/ runs, shortened, in a temporary folder.

The ``bash``/``sh``/``console`` blocks of ``README.md`` and ``docs/*.md`` run in order,
one temporary folder per Markdown file, with ``newtonform`` as this interpreter's
``python -m newtonform``. Long runs are shortened by regular expressions
(:data:`SHORTEN`: a few trials and steps, no Dask workers, no ``nice``). The files the
commands name (``my-shape.yaml``, ``grid9.yaml``, ``world.yaml``, ``path.yaml``) are
written first, from ``examples/`` and the formation file shown in docs/formation-files.md.

Skipped (:data:`SKIP`), since they need the network or run long:

- creating the environment (``python3.11 -m venv``, ``pip install``): the network;
- the test suite itself (``python -m pytest``): long, and it runs this test;
- ``benchmarks/``: minutes by design;
- ``dask scheduler``, ``dask worker`` and ``--scheduler``: a cluster on other machines;
- ``sphinx-build``: the documentation site, which tests/test_docs_site.py builds with
  exactly the README's command (once, with its gallery).
"""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: (pattern, reason): lines matching are not run.
SKIP = [
    (r"python3\.11 -m venv|pip install", "needs the network"),
    (r"-m pytest", "the test suite itself"),
    (r"benchmarks/", "a long benchmark"),
    (r"^dask (scheduler|worker)|--scheduler", "needs a Dask cluster on other machines"),
    (r"sphinx-build", "the documentation site: tests/test_docs_site.py runs this command"),
]

#: Skipped here but run by another test, so not counted among the skips.
RUN_ELSEWHERE = r"sphinx-build"

#: (pattern, replacement): shorten long runs.
SHORTEN = [
    (r"--trials \d+", "--trials 2"),
    (r"--steps \d+", "--steps 20"),
    (r"--workers \d+", "--workers 0"),
    (r"^nice -n \d+ ", ""),
]


def _blocks():
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        for i, m in enumerate(re.finditer(r"```(bash|sh|shell|console)\n(.*?)```", text, re.S)):
            yield pytest.param(doc, m.group(1), m.group(2), id=f"{doc.name}-{i}")


def _commands(lang: str, body: str) -> tuple[list[str], list[str]]:
    """The block's commands (continuations joined, comments dropped) and those skipped."""
    lines = body.replace("\\\n", " ").splitlines()
    if lang == "console":
        lines = [ln[2:] for ln in lines if ln.startswith("$ ")]
    run, skipped = [], []
    for ln in lines:
        ln = re.sub(r"(^|\s)#.*$", "", ln).strip()
        if not ln:
            continue
        if any(re.search(p, ln) for p, _ in SKIP):
            skipped.append(ln)
            continue
        for p, r in SHORTEN:
            ln = re.sub(p, r, ln)
        run.append(ln)
    return run, skipped


def _files(folder: Path) -> None:
    examples = ROOT / "examples"
    (folder / "examples").symlink_to(examples, target_is_directory=True)  # files that ship
    (folder / "my-shape.yaml").write_text((examples / "triangle-of-3.yaml").read_text())
    for name in ("world.yaml", "path.yaml"):
        (folder / name).write_text((examples / "obstacle-field" / name).read_text())
    text = (ROOT / "docs" / "formation-files.md").read_text(encoding="utf-8")
    grid9 = next(b for b in re.findall(r"```yaml\n(.*?)```", text, re.S) if "name: grid-9\n" in b)
    (folder / "grid9.yaml").write_text(grid9)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    made = {}

    def folder(doc: Path) -> Path:
        if doc not in made:
            made[doc] = tmp_path_factory.mktemp(doc.stem)
            _files(made[doc])
        return made[doc]

    return folder


@pytest.mark.slow
@pytest.mark.parametrize(("doc", "lang", "body"), list(_blocks()))
def test_doc_commands_run(doc, lang, body, folders):
    run, skipped = _commands(lang, body)
    if not run:
        pytest.skip(f"only skipped commands: {skipped}")
    cwd = folders(doc)
    nf = f"{shlex.quote(sys.executable)} -m newtonform"
    script = "set -e\n" + "\n".join(re.sub(r"(^|\s)newtonform(?=\s)", r"\1" + nf, ln) for ln in run)
    out = subprocess.run(
        ["bash", "-c", script], cwd=cwd, capture_output=True, text=True, timeout=600, check=False
    )
    assert out.returncode == 0, f"{doc.name}: {run}\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"


def _benchmark_lines():
    return sorted(
        {s for p in _blocks() for s in _commands(p.values[1], p.values[2])[1] if "benchmarks/" in s}
    )


def test_doc_commands_are_found_and_skips_are_few():
    found = [_commands(p.values[1], p.values[2]) for p in _blocks()]
    assert sum(len(r) for r, _ in found) >= 15
    # benchmarks are checked below, the site by tests/test_docs_site.py; the other skips are the
    # environment, the suite and a cluster
    skipped = [
        ln for _, s in found for ln in s if "benchmarks/" not in ln and not re.search(RUN_ELSEWHERE, ln)
    ]
    assert len(skipped) <= 8, skipped


@pytest.mark.slow
@pytest.mark.parametrize("line", _benchmark_lines())
def test_doc_benchmark_commands_name_real_scripts_and_flags(line):
    # a benchmark runs for minutes, but the script it names must exist and take the flags shown
    m = re.search(r"(benchmarks/\S+\.py)(.*)$", line)
    script, flags = ROOT / m.group(1), shlex.split(m.group(2))
    assert script.is_file(), line
    out = subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=300, check=False
    )
    assert out.returncode == 0, out.stderr[-2000:]
    for flag in (f.split("=")[0] for f in flags if f.startswith("--")):
        assert flag in out.stdout, f"{line}: {flag} is not an option of {script.name}"
