"""Peak memory and wall time of ``newtonform simulate`` at large N, for every law.

Each case runs ``newtonform simulate --formation F --method M --steps S`` (the default
``--distance-storage auto``: template storage for the built-in formations) in a fresh
Python process, with and without figures, and reports that process's peak resident set
size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, read by the process itself after the
command returned) and the wall time of the command, which includes loading the compiled
kernels from numba's disk cache (run once before to fill the cache). A law that the
memory check refuses up front prints its one-line message and exit code 2.

Usage::

    python benchmarks/bench_memory.py                          # polygon-20000, 3 steps
    python benchmarks/bench_memory.py --formation polygon-3000 --steps 5 --laws consensus
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

from newtonform.laws import LAWS

CHILD = """
import json, resource, sys, time
from newtonform.cli import main
t0 = time.perf_counter()
rc = main(sys.argv[1:])
wall = time.perf_counter() - t0
print(json.dumps({"rc": rc, "wall": wall,
                  "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}), file=sys.stderr)
"""


def measure(formation: str, method: str, steps: int, figures: bool) -> dict:
    """Peak RSS (kB), wall time (s), exit code and the last line of stderr of one CLI run."""
    with tempfile.TemporaryDirectory() as out:
        cmd = ["simulate", "--formation", formation, "--method", method, "--steps", str(steps)]
        cmd += ["--output-dir", out] + ([] if figures else ["--no-figures"])
        proc = subprocess.run([sys.executable, "-c", CHILD, *cmd], capture_output=True, text=True)
    lines = proc.stderr.strip().splitlines()
    stats = json.loads(lines[-1])
    stats["message"] = lines[-2] if len(lines) > 1 else ""
    return stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--formation", default="polygon-20000")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--laws", default=",".join(LAWS.names()), help="comma-separated methods")
    args = ap.parse_args()
    print(f"newtonform simulate --formation {args.formation} --steps {args.steps} --method M\n")
    print("| method | figures | exit | peak RSS | wall time | note |")
    print("|---|---|---|---|---|---|")
    for method in args.laws.split(","):
        for figures in (False, True):
            s = measure(args.formation, method, args.steps, figures)
            note = s["message"] if s["rc"] else ""
            print(
                f"| {method} | {'yes' if figures else 'no'} | {s['rc']} | {s['maxrss_kb'] / 1e6:.2f} GB "
                f"| {s['wall']:.1f} s | {note} |",
                flush=True,
            )
            if s["rc"]:
                break  # refused up front: the figures would be refused the same way


if __name__ == "__main__":
    main()
