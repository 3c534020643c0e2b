"""Plotting, kept apart from the numeric core.

Every function takes ``ax=None`` (a new figure when omitted), returns the
artists it drew and never calls ``plt.show()``. Modules: ``trajectory`` (runs),
``navigation`` (single-robot navigation), ``sweep`` (Monte Carlo results).
"""

__all__: list[str] = []  # the figures live in the submodules trajectory, navigation and sweep
