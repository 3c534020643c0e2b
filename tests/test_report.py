"""Tests of the sweep report: loading, summaries, figures, report.md and the CLI."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from newtonform import get_formation, random_initial_positions, simulate_batch
from newtonform.cli import main
from newtonform.exceptions import InputError
from newtonform.stats import wilson_interval
from newtonform.sweep.report import (
    fixed_parameters,
    load_results,
    method_labels,
    select_failed,
    summarize,
    variant_labels,
    varying_parameters,
    write_report,
)
from newtonform.sweep.results import RESULT_COLUMNS, rows_from_batch

Z2 = 1.959963984540054**2

# -- a small real results table -----------------------------------------------------------

FORMATIONS = ("polygon-3", "paper-triangle")
CASES = (  # method, weighting, adaptive
    ("newton-pairwise", "error", True),
    ("newton-pairwise", "error", False),
    ("newton-pairwise", "inverse", True),
    ("gradient-squared", "", True),
    ("consensus", "", True),
)
N_TRIALS, N_STEPS, STEP = 6, 400, 0.05


def _simulate() -> pd.DataFrame:
    frames = []
    for fi, name in enumerate(FORMATIONS):
        f = get_formation(name)
        x0 = random_initial_positions(
            f, n_trials=N_TRIALS, box=(0.0, 10.0), rng=np.random.SeedSequence(7, spawn_key=(fi,))
        )
        for method, weighting, adaptive in CASES:
            batch = simulate_batch(
                f,
                x0,
                n_steps=N_STEPS,
                step_size=STEP,
                step_rule="adaptive" if adaptive else "fixed",
                method=method,
                **({"weighting": weighting} if weighting else {}),
                record_every=None,
                tail=50,
            )
            params = {
                "method": method,
                "formation": name,
                "step_size": STEP,
                "box": 10.0,
                "n_steps": N_STEPS,
                "tolerance": batch.tolerance,
            }
            keys = [f"7/f{fi}/t{t}" for t in range(N_TRIALS)]
            frames.append(rows_from_batch(batch, params, np.arange(N_TRIALS), keys))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture(scope="module")
def results_df():
    df = _simulate()
    # the tests below need both outcomes in the data
    assert 0 < df["converged"].sum() < len(df)
    return df


@pytest.fixture(scope="module")
def results_dir(results_df, tmp_path_factory):
    d = tmp_path_factory.mktemp("results")
    half = len(results_df) // 2
    results_df.iloc[:half].to_parquet(d / "part-0.parquet", index=False)
    results_df.iloc[half:].to_parquet(d / "part-1.parquet", index=False)
    (d / "_sweep.json").write_text(json.dumps({"kind": "test manifest"}))
    return d


def _png_ok(path) -> bool:
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


# -- a hand-made table --------------------------------------------------------------------


def _hand_table() -> pd.DataFrame:
    base = {
        "formation": "paper-triangle",
        "n_robots": 6,
        "dim": 2,
        "step_size": 0.01,
        "box": 10.0,
        "n_steps": 1000,
        "tolerance": 0.05,
        "failed": False,
    }
    rows = []
    # newton-pairwise/error, adaptive: 3 of 4 converge
    for conv, step, err, osc, path, md in [
        (True, 100, 0.01, 0.002, 5.0, 0.5),
        (True, 200, 0.02, 0.004, 6.0, 0.4),
        (True, 300, 0.03, 0.006, 7.0, 0.3),
        (False, -1, 4.0, 0.1, 20.0, 0.2),
    ]:
        rows.append(
            {
                **base,
                "method": "newton-pairwise",
                "weighting": "error",
                "step_rule": "adaptive",
                "converged": conv,
                "convergence_step": step,
                "final_max_error": err,
                "oscillation": osc,
                "path_length_mean": path,
                "min_distance": md,
            }
        )
    # newton-pairwise/error, fixed step: 0 of 2, one stopped by a non-finite move
    for failed in (False, True):
        rows.append(
            {
                **base,
                "method": "newton-pairwise",
                "weighting": "error",
                "step_rule": "fixed",
                "converged": False,
                "convergence_step": -1,
                "final_max_error": 3.0,
                "oscillation": np.nan,
                "path_length_mean": 9.0,
                "min_distance": 0.1,
                "failed": failed,
            }
        )
    # consensus (no weighting), adaptive: 2 of 2
    for step in (50, 70):
        rows.append(
            {
                **base,
                "method": "consensus",
                "weighting": "",
                "step_rule": "adaptive",
                "converged": True,
                "convergence_step": step,
                "final_max_error": 0.001,
                "oscillation": 0.0,
                "path_length_mean": 4.0,
                "min_distance": 1.0,
            }
        )
    return pd.DataFrame(rows)


def test_method_labels_append_weighting_only_when_present():
    df = _hand_table()
    assert set(method_labels(df)) == {"newton-pairwise/error", "consensus"}


def test_varying_and_fixed_parameters():
    df = _hand_table()
    assert varying_parameters(df) == ["step_rule"]
    assert fixed_parameters(df) == {
        "n_robots": 6,
        "dim": 2,
        "step_size": 0.01,
        "box": 10.0,
        "n_steps": 1000,
        "tolerance": 0.05,
    }


def test_summarize_hand_made_table():
    s = summarize(_hand_table())
    assert list(s["method"]) == ["consensus", "newton-pairwise/error", "newton-pairwise/error"]
    assert list(s["step_rule"]) == ["adaptive", "adaptive", "fixed"]
    assert list(s["variant"]) == [
        "consensus, step_rule=adaptive",
        "newton-pairwise/error, step_rule=adaptive",
        "newton-pairwise/error, step_rule=fixed",
    ]
    assert s.attrs["varying"] == ["step_rule"] and s.attrs["fixed"]["tolerance"] == 0.05
    cons, adap, fixed = (s.iloc[i] for i in range(3))

    # 3 of 4: Wilson limits worked by hand in tests/test_stats.py (0.300642, 0.954413)
    assert (adap["n"], adap["successes"]) == (4, 3)
    assert adap["success_rate"] == 0.75
    assert adap["success_low"] == pytest.approx(0.300642, abs=1e-6)
    assert adap["success_high"] == pytest.approx(0.954413, abs=1e-6)
    # convergence steps of the 3 successes only: 100, 200, 300
    assert (adap["steps_median"], adap["steps_q25"], adap["steps_q75"]) == (200, 150, 250)
    assert adap["steps_iqr"] == 100
    # medians over all 4 trials
    assert adap["final_max_error_median"] == pytest.approx(0.025)  # (0.02 + 0.03) / 2
    assert adap["oscillation_median"] == pytest.approx(0.005)
    assert adap["path_length_median"] == pytest.approx(6.5)
    assert adap["min_distance_median"] == pytest.approx(0.35)
    assert adap["min_distance_min"] == pytest.approx(0.2)
    assert adap["n_failed"] == 0

    # 0 of 2: lower limit 0, upper z^2 / (n + z^2) = 3.841459 / 5.841459 = 0.657620
    assert (fixed["n"], fixed["successes"], fixed["n_failed"]) == (2, 0, 1)
    assert fixed["success_low"] == 0.0
    assert fixed["success_high"] == pytest.approx(0.657620, abs=1e-6)
    assert math.isnan(fixed["steps_median"]) and math.isnan(fixed["steps_iqr"])
    assert math.isnan(fixed["oscillation_median"])  # all NaN: no value, no warning

    # 2 of 2: lower n / (n + z^2) = 2 / 5.841459 = 0.342380, upper 1
    assert cons["success_low"] == pytest.approx(0.342380, abs=1e-6)
    assert cons["success_high"] == 1.0
    assert cons["steps_median"] == 60 and cons["steps_q25"] == 55


def test_summarize_confidence_level_changes_interval():
    s90 = summarize(_hand_table(), confidence=0.90).iloc[1]
    lo, hi = wilson_interval(3, 4, confidence=0.90)
    assert s90["success_low"] == pytest.approx(float(lo))
    assert s90["success_high"] == pytest.approx(float(hi))
    assert s90["success_high"] - s90["success_low"] < 0.954413 - 0.300642


def test_summarize_names_missing_columns():
    df = _hand_table().drop(columns=["oscillation", "min_distance"])
    with pytest.raises(InputError, match="oscillation, min_distance"):
        summarize(df)


def test_summarize_rejects_inconsistent_rows():
    df = _hand_table()
    df.loc[0, "convergence_step"] = -1
    with pytest.raises(InputError, match="marked converged but have a negative"):
        summarize(df)


def test_summarize_real_results_agree_with_groupby(results_df):
    s = summarize(results_df)
    # polygon-3 has 3 robots, paper-triangle 6: n_robots varies with the formation only
    assert varying_parameters(results_df) == ["n_robots", "step_rule"]
    assert len(s) == len(FORMATIONS) * len(CASES)
    assert s["n"].sum() == len(results_df) and (s["n"] == N_TRIALS).all()
    # the variant label carries adaptive (it varies within a formation), not n_robots
    assert "newton-pairwise/error, step_rule=fixed" in set(s["variant"])
    assert not any("n_robots" in v for v in s["variant"])
    labels = method_labels(results_df)
    for r in s.to_dict("records"):
        g = results_df[
            (results_df["formation"] == r["formation"])
            & (labels == r["method"])
            & (results_df["step_rule"] == r["step_rule"])
        ]
        conv = g["converged"].to_numpy()
        assert r["successes"] == conv.sum()
        lo, hi = wilson_interval(conv.sum(), len(g))
        assert (r["success_low"], r["success_high"]) == (float(lo), float(hi))
        if conv.any():
            assert r["steps_median"] == np.median(g["convergence_step"][conv])
        else:
            assert math.isnan(r["steps_median"])
        assert r["min_distance_min"] == g["min_distance"].min()
        assert r["final_max_error_median"] == np.median(g["final_max_error"])


def test_select_failed_round_robin_over_methods(results_df):
    picked = select_failed(results_df, "paper-triangle", 3)
    assert len(picked) == 3
    assert not picked["converged"].any()
    assert (picked["formation"] == "paper-triangle").all()
    # distinct methods first: three failing variants are shown before any repeats
    failing = set(
        variant_labels(results_df)[(results_df["formation"] == "paper-triangle") & ~results_df["converged"]]
    )
    assert len(set(picked["variant"])) == min(3, len(failing))
    assert select_failed(results_df, "no-such-shape", 3).empty


# -- loading ------------------------------------------------------------------------------


def test_load_results_reads_all_parts(results_dir, results_df):
    df = load_results(results_dir)
    assert len(df) == len(results_df)
    assert set(RESULT_COLUMNS) <= set(df.columns)
    assert df["converged"].dtype == bool
    pd.testing.assert_frame_equal(summarize(df), summarize(results_df))


def test_load_results_single_file(results_dir):
    df = load_results(results_dir / "part-1.parquet")
    assert 0 < len(df) < 60


def test_load_results_hive_partitions(results_df, tmp_path):
    results_df.to_parquet(tmp_path, partition_cols=["method"], index=False)
    df = load_results(tmp_path)
    assert len(df) == len(results_df)
    assert set(df["method"]) == set(results_df["method"])
    assert df["method"].dtype.name != "category"
    assert len(summarize(df)) == len(summarize(results_df))


def test_load_results_missing_path(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_results(tmp_path / "nope")


def test_load_results_no_parquet_files(tmp_path):
    (tmp_path / "_sweep.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match="no Parquet files"):
        load_results(tmp_path)


def test_load_results_names_missing_columns(results_df, tmp_path):
    results_df.drop(columns=["converged", "oscillation"]).to_parquet(tmp_path / "a.parquet")
    with pytest.raises(InputError, match=r"lack column\(s\) converged, oscillation"):
        load_results(tmp_path)


def test_load_results_unreadable_file(tmp_path):
    (tmp_path / "bad.parquet").write_bytes(b"this is not parquet")
    with pytest.raises(InputError, match="cannot read results"):
        load_results(tmp_path)


def test_load_results_no_rows(results_df, tmp_path):
    results_df.iloc[:0].to_parquet(tmp_path / "empty.parquet")
    with pytest.raises(InputError, match="hold no rows"):
        load_results(tmp_path)


# -- figures ------------------------------------------------------------------------------


def test_plot_success_rates_bars_and_intervals(results_df):
    from matplotlib.container import BarContainer

    from newtonform.plotting.sweep import new_figure, plot_success_rates

    s = summarize(results_df)
    fig, ax = new_figure()
    artists = plot_success_rates(s, ax=ax)
    bars = [a for a in artists if isinstance(a, BarContainer)]
    assert len(bars) == len(s)
    heights = sorted(b.patches[0].get_height() for b in bars)
    assert heights == sorted(s["success_rate"])
    # each bar has an error bar from its Wilson low to high
    for b in bars:
        seg = b.errorbar.lines[2][0].get_segments()[0]
        x = b.patches[0].get_x() + b.patches[0].get_width() / 2
        row = s[np.isclose(s["success_rate"], b.patches[0].get_height())]
        assert seg[0][0] == pytest.approx(x)
        assert any(
            np.allclose([seg[0][1], seg[1][1]], [lo, hi])
            for lo, hi in zip(row["success_low"], row["success_high"], strict=True)
        )
    assert ax.get_legend() is not None
    assert [t.get_text() for t in ax.get_xticklabels()] == list(FORMATIONS[::-1])


def test_plot_convergence_ecdf_ends_at_success_rate(results_df):
    from newtonform.plotting.sweep import plot_convergence_ecdf

    lines = plot_convergence_ecdf(results_df, formation="paper-triangle")
    s = summarize(results_df)
    s = s[s["formation"] == "paper-triangle"]
    assert len(lines) == len(s)
    ends = {ln.get_label().rsplit(" (", 1)[0]: ln.get_ydata()[-1] for ln in lines}
    for v, rate in zip(s["variant"], s["success_rate"], strict=True):
        assert ends[v] == pytest.approx(rate)
    assert all(ln.get_xdata()[-1] == N_STEPS for ln in lines)
    with pytest.raises(InputError, match="pass formation="):
        plot_convergence_ecdf(results_df)
    with pytest.raises(InputError, match="not in the results"):
        plot_convergence_ecdf(results_df, formation="cube")


def test_plot_failed_configurations_overlay(results_df):
    from newtonform.plotting.sweep import plot_failed_configurations

    artists = plot_failed_configurations(results_df, "paper-triangle", max_configs=2)
    fig = artists[0].figure
    axes = [a for a in fig.axes if a.collections]
    assert len(axes) == 2
    labels = {c.get_label() for c in axes[0].collections}
    assert {"robots (final)", "desired shape (fitted)"} <= labels
    # robots drawn where final_positions_of puts them
    row = select_failed(results_df, "paper-triangle", 1).iloc[0]
    from newtonform.sweep.results import final_positions_of

    robots = [c for c in axes[0].collections if c.get_label() == "robots (final)"][0]
    np.testing.assert_allclose(robots.get_offsets(), final_positions_of(row))


def test_plot_failed_configurations_unknown_formation_has_no_overlay(results_df):
    from newtonform.plotting.sweep import new_axes_grid, plot_failed_configurations

    df = results_df.assign(formation=results_df["formation"].replace("paper-triangle", "my-shape"))
    _, axes = new_axes_grid(1)
    plot_failed_configurations(df, "my-shape", max_configs=1, axes=axes)
    labels = {c.get_label() for c in axes[0].collections}
    assert labels == {"robots (final)"}


def test_plot_failed_configurations_errors(results_df):
    from newtonform.plotting.sweep import new_axes_grid, plot_failed_configurations

    ok = results_df[results_df["converged"]]
    with pytest.raises(InputError, match="no failed trials"):
        plot_failed_configurations(ok, "paper-triangle")
    _, axes = new_axes_grid(1)
    with pytest.raises(InputError, match="got 1 axes"):
        plot_failed_configurations(results_df, "paper-triangle", max_configs=3, axes=axes)


# -- the report ---------------------------------------------------------------------------


def test_write_report_files_and_markdown(results_dir, tmp_path):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    path = write_report(results_dir, tmp_path / "out")
    assert plt.get_fignums() == before  # no figure left open in pyplot
    assert path == tmp_path / "out" / "report.md"
    text = path.read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    expected = {
        "success_rates.png",
        "ecdf_polygon-3.png",
        "ecdf_paper-triangle.png",
        "failed_polygon-3.png",
        "failed_paper-triangle.png",
    }
    assert set(links) == expected
    for name in links:
        assert _png_ok(tmp_path / "out" / name), name
    # the results table (the first): header, alignment row, one line per summary row
    s = summarize(load_results(results_dir))
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| "))
    end = next(i for i in range(start, len(lines)) if not lines[i].startswith("| "))
    table = lines[start:end]
    assert table[0].startswith("| formation | method | `n_robots` | `step_rule` | trials | success")
    assert len(table) == 2 + len(s)
    first = s.iloc[0]
    assert (
        f"| {first['formation']} | {first['method']} | {first['n_robots']} | {first['step_rule']} | "
        f"{first['n']} | "
        f"{100 * first['success_rate']:.1f}% ({first['successes']}/{first['n']}) |"
    ) in text
    # definitions and fixed parameters from the data
    assert "below the tolerance 0.05" in text
    assert "Wilson interval" in text and "z = 1.9600" in text
    assert "(`step_size`): 0.05" in text and "(`n_steps`): 400" in text
    assert "(`step_rule`): varies (adaptive, fixed); the table rows are split by it" in text
    assert "(`n_robots`): varies (3, 6); it follows the formation" in text


def test_write_report_from_dataframe_without_failures(results_df, tmp_path):
    ok = results_df[results_df["converged"] & (results_df["formation"] == "polygon-3")]
    path = write_report(ok, tmp_path, n_failed_examples=2)
    text = path.read_text(encoding="utf-8")
    assert f"All {len(ok)} trials succeeded." in text
    assert not list(tmp_path.glob("failed_*.png"))
    assert "Results: `" not in text  # no source path for a DataFrame


def test_write_report_needs_full_schema(tmp_path):
    with pytest.raises(InputError, match="final_positions"):
        write_report(_hand_table(), tmp_path)
    assert not (tmp_path / "report.md").exists()


def test_numeric_modules_do_not_import_matplotlib():
    code = (
        "import sys, newtonform.stats, newtonform.sweep.report; "
        "print(any(m.split('.')[0] == 'matplotlib' for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- command line -------------------------------------------------------------------------


def test_cli_report_default_output_keeps_results_readable(results_df, tmp_path, capsys):
    d = tmp_path / "res"
    d.mkdir()
    results_df.to_parquet(d / "part-0.parquet", index=False)
    assert main(["report", str(d)]) == 0
    out = capsys.readouterr().out.strip()
    assert out == str(d / "_report" / "report.md")
    assert (d / "_report" / "success_rates.png").stat().st_size > 0
    # the report inside RESULTS does not disturb reading RESULTS as a table, nor a re-run
    assert len(pd.read_parquet(d)) == len(results_df)
    assert main(["report", str(d), "--output", str(tmp_path / "r2"), "--failed-examples", "1"]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "r2" / "report.md")


def test_cli_report_single_file_default_output(results_dir, capsys):
    f = results_dir / "part-0.parquet"
    assert main(["report", str(f)]) == 0
    report = results_dir.resolve().parent / f"{results_dir.name}-part-0-report" / "report.md"
    assert capsys.readouterr().out.strip() == str(report)
    # nothing is written inside the results folder: it still reads as one table
    assert not (results_dir / "part-0-report").exists()
    assert len(pd.read_parquet(results_dir)) > 0


def test_cli_report_single_file_outside_a_results_folder(results_df, tmp_path, capsys):
    f = tmp_path / "alone.parquet"
    results_df.to_parquet(f, index=False)
    assert main(["report", str(f)]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "alone-report" / "report.md")


def test_cli_report_refuses_output_inside_results_folder(results_dir, capsys):
    assert main(["report", str(results_dir), "--output", str(results_dir / "rep")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--output" in err and "inside the results folder" in err
    assert not (results_dir / "rep").exists()


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p / "missing", "does not exist"),
        (lambda p: p, "no Parquet files"),
    ],
)
def test_cli_report_bad_input_one_line_exit_2(tmp_path, capsys, make, message):
    target = make(tmp_path)
    assert main(["report", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(target) in err
    assert not (tmp_path / "missing").exists()


def test_cli_report_missing_column_and_bad_confidence(results_df, tmp_path, capsys):
    results_df.drop(columns=["min_distance"]).to_parquet(tmp_path / "a.parquet")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "min_distance" in err
    results_df.to_parquet(tmp_path / "a.parquet")
    assert main(["report", str(tmp_path), "--confidence", "95"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "confidence" in err


def test_sweep_then_report_end_to_end(tmp_path, capsys):
    from newtonform.sweep.run import SweepSpec, run_sweep

    spec = SweepSpec(
        methods=["newton-pairwise", "gradient-squared"],
        formations=["polygon-3", "paper-triangle"],
        grid={"weighting": ["error", "inverse"], "step_rule": ["adaptive"]},
        step_sizes=[0.05],
        trials=4,
        n_steps=300,
        chunk_size=2,
    )
    d = run_sweep(spec, tmp_path / "sweep", workers=0, progress=False)
    assert main(["report", str(d)]) == 0
    report = d / "_report" / "report.md"
    assert capsys.readouterr().out.strip() == str(report)
    text = report.read_text(encoding="utf-8")
    for method in ("newton-pairwise/error", "newton-pairwise/inverse", "gradient-squared/gershgorin"):
        assert f"| paper-triangle | {method} | 6 | 4 |" in text
    assert "(`box`): uniform in [0, 10]^dim" in text
    # the report directory does not make the results directory foreign to the sweep:
    # running the same sweep again finds every chunk done and accepts the directory
    run_sweep(spec, d, workers=0, progress=False)
    assert len(load_results(d)) == spec.n_trials_total


def test_report_draws_success_and_steps_against_each_varying_condition(tmp_path):
    from newtonform.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        methods=["gradient-squared", "consensus"],
        formations=["paper-triangle"],
        trials=6,
        n_steps=300,
        chunk_size=6,
        grid={"delay_steps": [0, 20], "update_prob": [1.0, 0.5]},
    )
    d = run_sweep(spec, tmp_path / "sweep", workers=0, progress=False)
    path = write_report(d, tmp_path / "out")
    text = path.read_text(encoding="utf-8")
    assert "## Against the conditions" in text
    for p in ("delay_steps", "update_prob"):
        name = f"against_{p}_paper-triangle.png"
        assert f"]({name})" in text and _png_ok(tmp_path / "out" / name)
    # each varying condition also splits the table
    s = summarize(load_results(d))
    assert len(s) == 2 * 2 * 2 and set(s.attrs["varying"]) == {"delay_steps", "update_prob"}
