"""Figures of Monte Carlo results (a results table or its summary).

``plot_success_rates`` (bar chart with Wilson intervals, from
:func:`newtonform.sweep.report.summarize`), ``plot_convergence_ecdf`` (fraction of
trials converged by each step, per method) and ``plot_failed_configurations``
(final positions of failed trials with the desired shape fitted over them).
Each takes ``ax=None`` (``axes=None`` for the multi-panel one), returns the
artists it drew and never calls ``plt.show()``. Figures created here are
:class:`matplotlib.figure.Figure` objects outside pyplot, so nothing is left
open in pyplot's state.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np

from ..exceptions import FormationError, InputError
from ..metrics import fit_template, shape_error
from ..stats import ecdf
from ..sweep.results import final_positions_of
from ..sweep.summary import select_failed, variant_labels, variant_order

__all__ = [
    "plot_against_parameter",
    "plot_success_rates",
    "plot_convergence_ecdf",
    "plot_failed_configurations",
    "new_figure",
    "new_axes_grid",
    "success_rates_figsize",
]


def new_figure(*, figsize=(7.0, 4.5), projection=None):
    """A new figure outside pyplot (constrained layout) and its one axes: ``(fig, ax)``."""
    from .trajectory import new_axes

    ax = new_axes(figsize=figsize, projection=projection)
    return ax.figure, ax


def new_axes_grid(n: int, *, ncols: int = 4, panel_size: float = 3.4, projection=None):
    """A new figure (outside pyplot) with ``n`` axes in rows of ``ncols``: ``(fig, axes)``.

    Cells of the last row beyond ``n`` stay empty.
    """
    from matplotlib.figure import Figure

    n = max(int(n), 1)
    ncols = max(1, min(int(ncols), n))
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(panel_size * ncols, panel_size * nrows + 0.4), layout="constrained")
    axes = [fig.add_subplot(nrows, ncols, i + 1, projection=projection) for i in range(n)]
    return fig, axes


def success_rates_figsize(summary) -> tuple[float, float]:
    """A figure size that fits :func:`plot_success_rates` of ``summary``."""
    n_bars = len(summary)
    longest = max((len(str(v)) for v in summary["variant"]), default=10)
    return (min(max(5.0, 1.5 + 0.45 * n_bars), 18.0) + 0.075 * longest + 1.0, 4.8)


def _palette(labels: list[str]) -> dict[str, tuple]:
    import matplotlib as mpl

    n = len(labels)
    if n <= 10:
        cmap = mpl.colormaps["tab10"]
        cols = [cmap(i) for i in range(n)]
    elif n <= 20:
        cmap = mpl.colormaps["tab20"]
        cols = [cmap(i) for i in range(n)]
    else:
        cmap = mpl.colormaps["viridis"]
        cols = [cmap(i / (n - 1)) for i in range(n)]
    return dict(zip(labels, cols, strict=True))


def _axes(ax, figsize=(7.0, 4.5), projection=None):
    return new_figure(figsize=figsize, projection=projection)[1] if ax is None else ax


def _legend_outside(ax, title: str):
    return ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize="small",
        title=title,
        title_fontsize="small",
        frameon=False,
    )


def plot_success_rates(summary, ax=None):
    """Success rate per method, grouped by formation, with Wilson interval error bars.

    Parameters
    ----------
    summary : pandas.DataFrame
        The output of :func:`newtonform.sweep.report.summarize` (columns ``formation``,
        ``variant``, ``n``, ``successes``, ``success_rate``, ``success_low``,
        ``success_high``).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    list
        The bar containers (one per bar) and the ``k/n`` text labels.
    """
    need = ("formation", "variant", "n", "successes", "success_rate", "success_low", "success_high")
    missing = [c for c in need if c not in summary.columns]
    if missing:
        raise InputError(
            f"plot_success_rates needs summary column(s) {', '.join(missing)}; "
            "pass the output of newtonform.sweep.report.summarize"
        )
    if len(summary) == 0:
        raise InputError("plot_success_rates needs a summary with at least one row")
    ax = _axes(ax, figsize=success_rates_figsize(summary))
    varying = [p for p in summary.attrs.get("varying", []) if p in summary.columns]
    keyed = summary.sort_values(["method", *varying], kind="stable") if "method" in summary else summary
    variants = list(dict.fromkeys(keyed["variant"]))
    colors = _palette(variants)
    formations = list(dict.fromkeys(summary["formation"]))
    n_bars = max(summary.groupby("formation", sort=False).size())
    width = 0.8 / n_bars
    artists, labelled = [], set()
    for gx, f in enumerate(formations):
        rows = summary[summary["formation"] == f]
        rows = rows.assign(_o=rows["variant"].map(variants.index)).sort_values("_o")
        offsets = (np.arange(len(rows)) - (len(rows) - 1) / 2) * width
        for dx, r in zip(offsets, rows.to_dict("records"), strict=True):
            rate, low, high = r["success_rate"], r["success_low"], r["success_high"]
            v = r["variant"]
            bar = ax.bar(
                gx + dx,
                rate,
                width * 0.92,
                color=colors[v],
                yerr=[[rate - low], [high - rate]],
                capsize=min(4.0, 60 * width),
                error_kw={"elinewidth": 1.0, "ecolor": "0.15"},
                label=v if v not in labelled else None,
            )
            labelled.add(v)
            artists.append(bar)
            artists.append(
                ax.text(
                    gx + dx,
                    high + 0.02,
                    f"{r['successes']}/{r['n']}",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    rotation=90 if width < 0.2 else 0,
                )
            )
    ax.set_xticks(range(len(formations)), formations)
    ax.set_xlim(-0.5, len(formations) - 0.5)
    ax.set_ylim(0.0, 1.22 if width < 0.2 else 1.12)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_xlabel("formation")
    ax.set_ylabel("success rate")
    conf = summary.attrs.get("confidence")
    level = f"{100 * conf:g}% " if conf is not None else ""
    ax.set_title(f"Success rate per method ({level}Wilson intervals)")
    ax.grid(axis="y", lw=0.5, alpha=0.5)
    ax.set_axisbelow(True)
    _legend_outside(ax, "method")
    return artists


def plot_convergence_ecdf(df, ax=None, *, formation: str | None = None):
    """Fraction of trials converged by each step, one curve per method.

    For each method (variant) of ``formation`` the curve is the empirical
    distribution function of ``convergence_step`` over the successful trials,
    divided by the number of all the method's trials
    (:func:`newtonform.stats.ecdf` with ``n_total``); it runs to the last
    simulated step, where its height is the success rate.

    Parameters
    ----------
    df : pandas.DataFrame
        A results table (one row per trial).
    ax : matplotlib.axes.Axes, optional
    formation : str, optional
        Required when ``df`` holds several formations.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    missing = [c for c in ("formation", "converged", "convergence_step") if c not in df.columns]
    if missing:
        raise InputError(f"plot_convergence_ecdf needs column(s) {', '.join(missing)}")
    forms = list(dict.fromkeys(df["formation"]))
    if formation is None:
        if len(forms) != 1:
            raise InputError(
                f"the results hold {len(forms)} formations ({', '.join(map(str, forms))}); pass formation="
            )
        formation = forms[0]
    if formation not in forms:
        raise InputError(
            f"formation {formation!r} is not in the results; they hold: {', '.join(map(str, forms))}"
        )
    ax = _axes(ax, figsize=(8.0, 4.5))
    order = variant_order(df)
    colors = _palette(order)
    labels = variant_labels(df)
    mask = (df["formation"] == formation).to_numpy()
    sub, labels = df[mask], labels[mask]
    artists = []
    horizon_all = 0.0
    for v in order:
        rows = sub[labels == v]
        if rows.empty:
            continue
        conv = rows["converged"].to_numpy(dtype=bool)
        steps = rows["convergence_step"].to_numpy(dtype=float)[conv]
        x, frac = ecdf(steps, n_total=len(rows))
        horizon = float(rows["n_steps"].max()) if "n_steps" in rows else float(x.max(initial=0.0))
        horizon_all = max(horizon_all, horizon)
        last = frac[-1] if frac.size else 0.0
        xs = np.concatenate([[0.0], x, [horizon]])
        ys = np.concatenate([[0.0], frac, [last]])
        artists += ax.step(
            xs, ys, where="post", color=colors[v], lw=1.5, label=f"{v} ({int(conv.sum())}/{len(rows)})"
        )
    ax.set_xlim(0.0, horizon_all if horizon_all > 0 else 1.0)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("step")
    ax.set_ylabel("fraction of trials converged")
    ax.set_title(f"Convergence steps: {formation}")
    ax.grid(lw=0.5, alpha=0.5)
    _legend_outside(ax, "method (successes/trials)")
    return artists


def _template_for(formation: str, n_robots: int, dim: int, template):
    """``(points, edges)`` of the desired shape, or ``(None, [])`` when there is none."""
    if template is False:
        return None, []
    if template is None:
        from ..shapes import get_formation

        try:
            f = get_formation(formation)
        except FormationError:
            return None, []
    else:
        f = template
    if hasattr(f, "template"):
        pts, edges = np.asarray(f.template, dtype=float), list(f.edges)
    else:
        pts, edges = np.asarray(f, dtype=float), []
    if pts.shape != (n_robots, dim):
        if template is None:  # a file-based formation named like a built-in
            return None, []
        raise InputError(
            f"the template has shape {pts.shape}; the trials of {formation!r} have ({n_robots}, {dim})"
        )
    return pts, edges


def plot_failed_configurations(
    df, formation: str, *, max_configs: int = 4, axes=None, template=None, ncols: int = 4
):
    """Final configurations of a few failed trials, the desired shape fitted over each.

    The trials are chosen by :func:`newtonform.sweep.report.select_failed`
    (round-robin over the methods). Each panel shows the final positions
    (:func:`newtonform.sweep.results.final_positions_of`) as numbered dots and, when
    the formation's template is known, the template moved rigidly onto them by
    :func:`newtonform.metrics.fit_template` (open circles, its edges dashed,
    grey lines from each robot to its place). 3-D formations are drawn on 3-D
    axes when ``axes`` is omitted, else projected on the first two coordinates.

    Parameters
    ----------
    df : pandas.DataFrame
        A results table with ``final_positions``, ``n_robots`` and ``dim``.
    formation : str
        The formation whose failures to draw.
    max_configs : int, default 4
    axes : sequence of matplotlib.axes.Axes, optional
        At least as many as the trials drawn; default a new figure
        (:func:`new_axes_grid`).
    template : None, False, Formation or array_like (n_robots, dim)
        The desired shape; ``None`` looks the name up among the built-in
        formations (no overlay when it is not one), ``False`` draws no overlay.
    ncols : int, default 4
        Panels per row of a new figure.

    Returns
    -------
    list
        The artists drawn; ``artists[0].figure`` is the figure.

    Raises
    ------
    InputError
        No failed trial of ``formation`` in ``df``, too few ``axes``, or a
        template of the wrong shape.
    """
    missing = [c for c in ("final_positions", "n_robots", "dim", "final_max_error") if c not in df.columns]
    if missing:
        raise InputError(f"plot_failed_configurations needs column(s) {', '.join(missing)}")
    rows = select_failed(df, formation, max_configs)
    if rows.empty:
        raise InputError(f"no failed trials of formation {formation!r} in the results")
    records = rows.to_dict("records")
    dims = {int(r["dim"]) for r in records}
    three = dims == {3} and axes is None
    if axes is None:
        fig, axes = new_axes_grid(
            len(records), ncols=ncols, projection="3d" if three else None, panel_size=4.0 if three else 3.4
        )
        fig.suptitle(f"Failed final configurations: {formation}")
    else:
        axes = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(axes) < len(records):
            raise InputError(
                f"plot_failed_configurations draws {len(records)} trials but got {len(axes)} axes"
            )
    artists = []
    for i, (ax, r) in enumerate(zip(axes, records, strict=False)):
        artists += _draw_configuration(ax, r, formation, template, legend=(i == 0))
    return artists


def _draw_configuration(ax, row, formation, template, *, legend: bool):
    x = final_positions_of(row)
    n, dim = x.shape
    pts, edges = _template_for(formation, n, dim, template)
    three = getattr(ax, "name", "") == "3d" and dim >= 3
    k = 3 if three else 2

    def coords(a):
        a = a if a.shape[1] >= k else np.hstack([a, np.zeros((len(a), k - a.shape[1]))])
        return [a[:, j] for j in range(k)]

    artists = []
    title = "\n".join(textwrap.wrap(str(row["variant"]), 34))
    title += f"\ntrial {row['trial']}: max error {row['final_max_error']:.3g}"
    if dim > k:
        title += f" (x1-x{k} projection)" if k == 3 else " (x1-x2 projection)"
    if pts is not None:
        fitted = fit_template(x, pts)
        for i, j in edges:
            artists += ax.plot(*coords(fitted[[i, j]]), ls="--", lw=0.7, color="0.7")
        for i in range(n):
            artists += ax.plot(*coords(np.vstack([x[i], fitted[i]])), lw=0.8, color="0.45")
        artists.append(
            ax.scatter(
                *coords(fitted),
                s=110,
                facecolors="none",
                edgecolors="0.25",
                linewidths=1.0,
                label="desired shape (fitted)",
            )
        )
        title += f", shape error {float(shape_error(x, pts)):.3g}"
    artists.append(ax.scatter(*coords(x), s=28, color="C3", zorder=3, label="robots (final)"))
    if n <= 20:
        for i, c in enumerate(zip(*coords(x), strict=True)):
            if three:
                artists.append(ax.text(*c, f" {i}", fontsize=7))
            else:
                artists.append(ax.annotate(str(i), c, textcoords="offset points", xytext=(4, 4), fontsize=7))
    ax.set_title(title, fontsize="small")
    ax.set_xlabel("x1", fontsize="small")
    ax.set_ylabel("x2" if dim >= 2 else "", fontsize="small")
    ax.tick_params(labelsize="x-small")
    if three:
        ax.set_zlabel("x3", fontsize="small")
        ax.set_box_aspect(None, zoom=0.8)  # room for the tick and axis labels
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.set_aspect("equal", adjustable="datalim")
    if legend:
        ax.legend(fontsize="x-small", loc="best")
    return artists


def plot_against_parameter(summary, parameter: str, formation: str, axes=None):
    """Success rate (with its Wilson interval) and median steps against one grid parameter.

    One line per method and per value of the other varying parameters, for the
    rows of ``formation``; the x axis is ``parameter`` (a numeric condition such as
    ``noise_std`` or ``delay_steps``).

    Parameters
    ----------
    summary : pandas.DataFrame
        The output of :func:`newtonform.sweep.summary.summarize`.
    parameter : str
        A numeric column of the summary that varies.
    formation : str
    axes : sequence of two matplotlib axes, optional
        Success rate, then median steps; a new figure when omitted.

    Returns
    -------
    list
        The lines and error bars drawn.
    """
    if parameter not in summary.columns:
        raise InputError(f"plot_against_parameter: {parameter!r} is not a column of the summary")
    rows = summary[summary["formation"] == formation]
    if rows.empty:
        raise InputError(f"plot_against_parameter: no summary rows for formation {formation!r}")
    if axes is None:
        fig, axes = new_axes_grid(2, ncols=2, panel_size=4.2)
    ax_s, ax_m = axes
    others = [
        p
        for p in summary.attrs.get("varying", [])
        if p in rows.columns and p != parameter and p not in ("n_robots", "dim")
    ]
    key = rows["method"].astype(str)
    for p in others:
        key = key + ", " + p + "=" + rows[p].astype(str)
    labels = list(dict.fromkeys(key))
    colors = _palette(labels)
    artists = []
    for label in labels:
        r = rows[key == label].sort_values(parameter)
        x = r[parameter].to_numpy(dtype=float)
        rate = r["success_rate"].to_numpy(dtype=float)
        err = [rate - r["success_low"].to_numpy(dtype=float), r["success_high"].to_numpy(dtype=float) - rate]
        artists.append(
            ax_s.errorbar(x, rate, yerr=err, marker="o", ms=4, capsize=3, color=colors[label], label=label)
        )
        artists += ax_m.plot(
            x, r["steps_median"].to_numpy(dtype=float), marker="o", ms=4, color=colors[label], label=label
        )
    ax_s.set_ylim(-0.03, 1.05)
    ax_s.set_xlabel(parameter)
    ax_s.set_ylabel("success rate")
    ax_s.set_title(f"{formation}: success rate")
    ax_m.set_xlabel(parameter)
    ax_m.set_ylabel("median convergence step (successes)")
    ax_m.set_title(f"{formation}: median steps")
    ax_s.legend(fontsize="x-small", loc="best")
    return artists
