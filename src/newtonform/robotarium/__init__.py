"""The Robotarium: a drop-in for its simulator's (``rps``) functions, and experiments for it.

Functions with the names, signatures, keyword names and defaults of ``rps`` 2.1.0
(``rps.utilities.barrier_certificates`` and ``rps.utilities.transformations``), arrays in
its ``2 x N`` / ``3 x N`` convention, so that a script written against ``rps`` runs
with its barrier QPs solved exactly and compiled by changing one import
(``docs/robotarium-dropin.md``)::

    from newtonform.robotarium import create_si_barrier_certificate

The barrier certificates solve the very QP that ``rps`` poses (same rows, same
octagon), exactly (Hildreth's method finished by an exact active-set solver,
:mod:`newtonform.safety.exact`) where ``rps`` stops cvxopt at a 1e-2 tolerance. The
functions are imported when first used: importing this package loads neither NumPy
nor numba.

:func:`newtonform.robotarium.export.export_experiment` (``newtonform robotarium
export``) writes an experiment that the Robotarium accepts: a main script and the law
in plain NumPy, against ``rps`` only (``docs/robotarium.md``).
"""

from importlib import import_module

__all__ = [
    "create_si_barrier_certificate",
    "create_si_barrier_certificate_with_boundary",
    "create_uni_barrier_certificate",
    "create_uni_barrier_certificate_with_boundary",
    "create_si_to_uni_mapping",
    "create_uni_to_si_mapping",
    "create_si_to_uni_dynamics",
]

_LAZY = {
    "create_si_barrier_certificate": ".barriers",
    "create_si_barrier_certificate_with_boundary": ".barriers",
    "create_uni_barrier_certificate": ".barriers",
    "create_uni_barrier_certificate_with_boundary": ".barriers",
    "create_si_to_uni_mapping": ".transformations",
    "create_uni_to_si_mapping": ".transformations",
    "create_si_to_uni_dynamics": ".transformations",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
