"""Every shell command shown in the README and docs/ runs, shortened, in a temporary folder.

The ``bash``/``sh``/``console`` blocks of ``README.md`` and ``docs/*.md`` run in order,
one temporary folder per Markdown file: a block of ``newtonform ...`` lines (and shell
variables they use, expanded by bash) runs each through ``newtonform.cli.main`` in this
process (what ``python -m newtonform`` runs, without an interpreter start per command),
any other block in bash with ``newtonform`` as this interpreter's ``python -m newtonform``.
Long runs are shortened by regular expressions (:data:`SHORTEN`: a few trials and steps,
no Dask workers, no ``nice``). The files the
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

import functools
import re
import shlex
import subprocess
import sys
import warnings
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
    (r"--steps (\d+)", lambda m: f"--steps {min(int(m.group(1)), 20)}"),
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


#: Characters that make a line more than one plain command (bash runs such a block).
SHELL_SYNTAX = re.compile(r"[$|&;<>`()*?=\\]")


#: A line that only sets a shell variable (``C="--trials 2 ..."``).
ASSIGNMENT = re.compile(r"^[A-Za-z_]\w*=")


def _in_process(run: list[str]) -> list[list[str]] | None:
    """The block's argument lists if every line is a plain ``newtonform`` command, else None.

    A block of variable assignments and ``newtonform`` lines that use them is expanded by
    bash (each ``newtonform`` line prints its arguments instead of running) and counts too.
    """
    if all(ASSIGNMENT.match(ln) or ln.startswith("newtonform ") for ln in run) and any(
        SHELL_SYNTAX.search(ln) for ln in run
    ):
        script = "set -e\nnewtonform() { printf '%s\\0' \"$@\"; printf '\\n'; }\n" + "\n".join(run)
        out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, timeout=60, check=True)
        return [ln.split("\0") for ln in out.stdout.split("\0\n")[:-1]]  # "arg\0arg\0\n" per line
    if any(SHELL_SYNTAX.search(ln) for ln in run):
        return None
    argvs = [shlex.split(ln) for ln in run]
    return [a[1:] for a in argvs] if all(a and a[0] == "newtonform" for a in argvs) else None


def _main(argv: list[str]) -> int:
    """``newtonform ARGV`` in this process, warnings shown as a fresh interpreter shows them."""
    from newtonform.cli import main

    with warnings.catch_warnings():
        warnings.resetwarnings()
        warnings.simplefilter("default")
        try:
            return main(argv)
        except SystemExit as exc:  # --help
            return 0 if exc.code is None else exc.code


@pytest.mark.slow
@pytest.mark.parametrize(("doc", "lang", "body"), list(_blocks()))
def test_doc_commands_run(doc, lang, body, folders, monkeypatch, capsys):
    run, skipped = _commands(lang, body)
    if not run:
        pytest.skip(f"only skipped commands: {skipped}")
    cwd = folders(doc)
    argvs = _in_process(run)
    if argvs is not None:
        # plain commands run in this process: no interpreter start-up and no reloading of the
        # compiled kernels per command (the same code as `python -m newtonform`)
        monkeypatch.chdir(cwd)
        for argv in argvs:
            line = shlex.join(["newtonform", *argv])
            rc = _main(argv)
            out = capsys.readouterr()
            assert rc == 0, f"{doc.name}: {line}\n{out.out[-2000:]}\n{out.err[-3000:]}"
        return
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


@functools.cache
def _script_help(script: Path) -> subprocess.CompletedProcess:
    """``python SCRIPT --help``, once per script (several lines may name the same one)."""
    return subprocess.run(
        [sys.executable, str(script), "--help"], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.mark.slow
@pytest.mark.parametrize("line", _benchmark_lines())
def test_doc_benchmark_commands_name_real_scripts_and_flags(line):
    # a benchmark runs for minutes, but the script it names must exist and take the flags shown
    m = re.search(r"(benchmarks/\S+\.py)(.*)$", line)
    script, flags = ROOT / m.group(1), shlex.split(m.group(2))
    assert script.is_file(), line
    out = _script_help(script)
    assert out.returncode == 0, out.stderr[-2000:]
    for flag in (f.split("=")[0] for f in flags if f.startswith("--")):
        assert flag in out.stdout, f"{line}: {flag} is not an option of {script.name}"
