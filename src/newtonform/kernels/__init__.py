"""Compiled (numba) kernels of the formation laws, batched over trials.

These are what :func:`newtonform.simulate_batch` and the controllers run. The
literal implementation of the equations (:mod:`newtonform.laws.literal`)
and the NumPy-vectorized one (``pairwise_directions_numpy`` and the
controllers' ``_step_numpy``) stay as the references the kernels are tested and
benchmarked against.

Compilation is cached on disk (``cache=True``); :func:`warmup` compiles the
common signatures and reports how long that took.
"""

from .engine import EngineResult, observe, run_batch, warmup
from .step import (
    MAX_COORDINATE,
    KernelStep,
    LawSpec,
    check_magnitude,
    consensus_step,
    gradient_step,
    kernel_step,
    newton_pairwise_step,
    pairwise_directions,
)

__all__ = [
    "MAX_COORDINATE",
    "EngineResult",
    "KernelStep",
    "LawSpec",
    "check_magnitude",
    "consensus_step",
    "gradient_step",
    "kernel_step",
    "observe",
    "newton_pairwise_step",
    "pairwise_directions",
    "run_batch",
    "warmup",
]
