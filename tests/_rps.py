"""Where the vendored Robotarium simulator (``rps`` 2.1.0) is, for the tests that run it.

The project's layout puts it at ``../shared/vendor/robotarium_python_simulator`` beside
the checkout; ``NEWTONFORM_RPS`` names another folder. ``RPS`` is the first of these that
holds the ``rps`` package (the last candidate when none does: the tests then skip, naming it).
"""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_VENDORED = Path("shared") / "vendor" / "robotarium_python_simulator"
_CANDIDATES = [
    *([Path(os.environ["NEWTONFORM_RPS"])] if os.environ.get("NEWTONFORM_RPS") else []),
    ROOT.parent / _VENDORED,  # ../shared beside the checkout
    ROOT.parent.parent / _VENDORED,  # a worktree one folder further down
]
RPS = next((p for p in _CANDIDATES if (p / "rps").is_dir()), _CANDIDATES[0])
