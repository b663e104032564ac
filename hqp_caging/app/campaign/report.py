"""The comparison report of a campaign: Markdown tables, findings and figures.

:func:`write_report` reads the tidy results table (and the path samples) and
writes ``report.md`` with, per controller/solver:

* outcome: runs, failed runs, success rate (Wilson 95 % interval), time to
  deliver, path length and energy from thrust (medians);
* constraints: smallest and largest inter-boat distance, runs below 8 m /
  above 20 m, crossed runs, speed-limit violations, backward motion;
* merger: set-based task activations/deactivations per run (chattering),
  merge time (median and p95; medians over runs of each run's per-merge
  median and p95), solver fallbacks and failures;

then NSB and each HQP solver paired on the same scenarios and seeds (sign
test on the runs where only one succeeded, paired medians of time, path and
energy) and findings stated from these numbers, whichever way they go.
Figures: ``boxplots.png`` (one panel per metric), ``paths.png`` (every run's
paths overlaid, one panel per controller), ``success_vs_current.png`` and
``success_vs_bearing.png``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from hqp_caging.app.campaign.metrics import BACKWARD_THRESHOLD, METRICS
from hqp_caging.app.campaign.store import identity_digest
from hqp_caging.app.compare_options import DEFAULT_BOX_METRICS
from hqp_caging.errors import ConfigError

__all__ = [
    "DEFAULT_BOX_METRICS",
    "FIGURES",
    "check_metrics",
    "group_labels",
    "paired",
    "sign_test",
    "summary_table",
    "wilson",
    "write_report",
]

FIGURES = ("boxplots.png", "paths.png", "success_vs_current.png", "success_vs_bearing.png")


def check_metrics(names: Sequence[str]) -> list[str]:
    """Validate metric names for box plots.

    Raises:
        ConfigError: an empty list, an unknown name or a non-numeric metric.
    """
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise ConfigError("--metrics", "", "needs at least one metric name")
    numeric = [m.name for m in METRICS.values() if m.kind in ("float", "int")]
    for n in names:
        if n not in METRICS:
            raise ConfigError("--metrics", n, "unknown metric; available: " + ", ".join(numeric))
        if METRICS[n].kind not in ("float", "int"):
            raise ConfigError(
                "--metrics", n, "not a numeric metric; available: " + ", ".join(numeric)
            )
    return names


def group_labels(df: pd.DataFrame) -> list[str]:
    """Controller/solver labels: ``nsb`` first, then HQP solvers in order of appearance."""
    labels = list(dict.fromkeys(df["label"].tolist()))
    return sorted(labels, key=lambda x: (x != "nsb", labels.index(x)))


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (95 % by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def sign_test(k: int, m: int) -> float:
    """Two-sided exact sign test: p-value of k vs m discordant outcomes under p = 1/2."""
    n = k + m
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(k, m) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _f(x: Any, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)) or x is pd.NA:
        return "-"
    return f"{x:.{digits}f}"


def _ok(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] == "ok"]


def _stat(series: pd.Series, how: str) -> float:
    """``series.<how>()`` as a float over the non-missing values; nan if there are none."""
    values = series.dropna().astype(float)
    if not len(values):
        return 0.0 if how == "sum" else math.nan
    return float(getattr(values, how)())


def _med(df: pd.DataFrame, column: str) -> float:
    """The median of ``column`` (nan where the table has no such column: an older campaign)."""
    return _stat(df[column], "median") if column in df.columns else math.nan


def _count(series: pd.Series) -> tuple[int, int]:
    """(sum, number of runs with a nonzero value)."""
    s = series.fillna(0)
    return int(s.sum()), int((s > 0).sum())


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per controller/solver with the report's numbers (unformatted)."""
    rows = []
    for label in group_labels(df):
        g = df[df["label"] == label]
        ok = _ok(g)
        n = len(g)
        k = int(g["success"].fillna(False).sum())
        lo, hi = wilson(k, n)
        succ = ok[ok["success"].fillna(False)]
        sv, sv_runs = _count(ok["speed_violations"])
        bt, bt_runs = _count(ok["backward_ticks"])
        fb, fb_runs = _count(ok["solver_fallbacks"])
        fl, fl_runs = _count(ok["solver_failures"])
        rows.append(
            {
                "label": label,
                "runs": n,
                "failed_runs": int((g["status"] != "ok").sum()),
                "success": k,
                "success_rate": k / n if n else math.nan,
                "success_lo": lo,
                "success_hi": hi,
                "captured_rate": float(g["captured"].fillna(False).mean()) if n else math.nan,
                "time_to_deliver_s": _stat(succ["time_to_deliver_s"], "median"),
                "approach_made_good_mps": _stat(succ["approach_made_good_mps"], "median"),
                "transport_made_good_mps": _stat(succ["transport_made_good_mps"], "median"),
                "approach_along_mps": _med(succ, "approach_along_mps"),
                "transport_along_mps": _med(succ, "transport_along_mps"),
                "path_length_m": _stat(succ["path_length_m"], "median"),
                "energy_J": _stat(succ["energy_J"], "median"),
                "min_distance_m": _stat(ok["min_distance_m"], "min"),
                "max_distance_m": _stat(ok["max_distance_m"], "max"),
                "close_runs": int(ok["close"].fillna(False).sum()),
                "close_s": _stat(ok["close_s"], "sum"),
                "far_runs": int(ok["far"].fillna(False).sum()),
                "far_s": _stat(ok["far_s"], "sum"),
                "crossed_runs": int(ok["crossed"].fillna(False).sum()),
                "speed_violations": sv,
                "speed_violation_runs": sv_runs,
                "max_speed_mps": _stat(ok["max_speed_mps"], "max"),
                "max_backward_speed_mps": _stat(ok["max_backward_speed_mps"], "max"),
                "backward_ticks": bt,
                "backward_runs": bt_runs,
                "set_activations": _stat(ok["set_activations"], "mean"),
                "set_deactivations": _stat(ok["set_deactivations"], "mean"),
                "merge_us_median": _stat(ok["merge_us_median"], "median"),
                "merge_us_p95": _stat(ok["merge_us_p95"], "median"),
                "tick_us": _stat(ok["tick_us"], "median"),
                "solver_fallbacks": fb,
                "solver_fallback_runs": fb_runs,
                "solver_failures": fl,
                "solver_failure_runs": fl_runs,
            }
        )
    return pd.DataFrame(rows)


def paired(df: pd.DataFrame, a: str, b: str) -> dict[str, Any]:
    """Compare labels ``a`` and ``b`` on the runs they share (same scenario and seed).

    Returns: pairs, both / only_a / only_b / neither successes, the sign-test
    p-value, and medians of b - a for time to deliver, path length and energy
    over the pairs where both succeeded.
    """
    cols = [
        "scenario_hash",
        "seed",
        "status",
        "success",
        "time_to_deliver_s",
        "path_length_m",
        "energy_J",
    ]
    left = df[df["label"] == a][cols]
    right = df[df["label"] == b][cols]
    m = left.merge(right, on=["scenario_hash", "seed"], suffixes=("_a", "_b"))
    sa = m["success_a"].fillna(False).astype(bool)
    sb = m["success_b"].fillna(False).astype(bool)
    both = m[sa & sb]
    only_a, only_b = int((sa & ~sb).sum()), int((~sa & sb).sum())
    out: dict[str, Any] = {
        "pairs": len(m),
        "both": len(both),
        "only_a": only_a,
        "only_b": only_b,
        "neither": int((~sa & ~sb).sum()),
        "p_value": sign_test(only_a, only_b),
    }
    for col in ("time_to_deliver_s", "path_length_m", "energy_J"):
        diff = both[f"{col}_b"] - both[f"{col}_a"]
        out[f"{col}_diff"] = float(diff.median()) if len(diff) else math.nan
        out[f"{col}_b_lower"] = int((diff < 0).sum())
    return out


def _md(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
    out[1] = "|---|" + "|".join("---:" for _ in header[1:]) + "|"
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _tables(st: pd.DataFrame) -> list[str]:
    lines = ["## Outcome", ""]
    lines += _md(
        [
            "controller",
            "runs",
            "failed runs",
            "success [95 % CI]",
            "captured",
            "time to deliver [s]",
            "made good: approach / transport [m/s]",
            "along the track: approach / transport [m/s]",
            "path length [m]",
            "thrust energy [J]",
        ],
        [
            [
                r.label,
                str(r.runs),
                str(r.failed_runs),
                f"{r.success}/{r.runs} = {100 * r.success_rate:.1f} % "
                f"[{100 * r.success_lo:.1f}, {100 * r.success_hi:.1f}]",
                f"{100 * r.captured_rate:.1f} %",
                _f(r.time_to_deliver_s),
                f"{_f(r.approach_made_good_mps, 2)} / {_f(r.transport_made_good_mps, 2)}",
                f"{_f(r.approach_along_mps, 2)} / {_f(r.transport_along_mps, 2)}",
                _f(r.path_length_m),
                _f(r.energy_J, 0),
            ]
            for r in st.itertuples()
        ],
    )
    lines += [
        "",
        "Time, speeds made good (straight-line distance over the phase's time: the "
        "barycenter to the object's position at capture, then that point to the goal), "
        "speeds along the track (the length flown over the same times: the barycenter's, "
        "then the object's), path (both boats) and energy: medians over the successful runs. "
        "Failed runs (error, timeout, crashed) count as unsuccessful.",
        "",
        "## Constraints",
        "",
    ]
    lines += _md(
        [
            "controller",
            "min distance [m]",
            "max distance [m]",
            "runs < 8 m (time [s])",
            "runs > 20 m (time [s])",
            "crossed runs",
            "speed-limit violations: ticks (runs)",
            "max speed [m/s]",
            "max backward [m/s]",
            f"backward > {BACKWARD_THRESHOLD} m/s: ticks (runs)",
        ],
        [
            [
                r.label,
                _f(r.min_distance_m, 2),
                _f(r.max_distance_m, 2),
                f"{r.close_runs} ({_f(r.close_s)})",
                f"{r.far_runs} ({_f(r.far_s)})",
                str(r.crossed_runs),
                f"{r.speed_violations} ({r.speed_violation_runs})",
                _f(r.max_speed_mps, 6),
                _f(r.max_backward_speed_mps, 3),
                f"{r.backward_ticks} ({r.backward_runs})",
            ]
            for r in st.itertuples()
        ],
    )
    lines += [
        "",
        "Distances: true inter-boat distance while the formation moves (APPROACH to RELEASE), "
        "smallest and largest over all runs. Speed limit: commanded speed > v_max + 1e-6 m/s. "
        "Backward: TRANSPORT ticks whose command opposes the advancing direction.",
        "",
        "## Merger",
        "",
    ]
    lines += _md(
        [
            "controller",
            "set-task activations / deactivations per run",
            "merge time median [us]",
            "merge time p95 [us]",
            "supervisor + merge median [us]",
            "solver fallbacks: ticks (runs)",
            "solver failures: ticks (runs)",
        ],
        [
            [
                r.label,
                f"{_f(r.set_activations)} / {_f(r.set_deactivations)}",
                _f(r.merge_us_median, 0),
                _f(r.merge_us_p95, 0),
                _f(r.tick_us, 0),
                f"{r.solver_fallbacks} ({r.solver_fallback_runs})",
                f"{r.solver_failures} ({r.solver_failure_runs})",
            ]
            for r in st.itertuples()
        ],
    )
    lines += [
        "",
        "Merge time: per run, the median and the 95th percentile of the merger's wall time per "
        "call (both boats); the table gives the median over runs of each. It depends on the "
        "machine's load and is not part of the table's identity. Fallback: the chosen HQP "
        "backend did not give the answer (the chain did); failure: no QP backend answered "
        "(NSB or zero velocity used) or a tick failed safely.",
        "",
    ]
    return lines


def _ratio_text(a: float, b: float, name_a: str, name_b: str) -> str:
    if not (math.isfinite(a) and math.isfinite(b)) or a <= 0 or b <= 0:
        return "not measured"
    if a < b:
        return f"{name_a} {a:.0f} us vs {name_b} {b:.0f} us: {name_a} is {b / a:.1f}x faster"
    return f"{name_a} {a:.0f} us vs {name_b} {b:.0f} us: {name_b} is {a / b:.1f}x faster"


def _findings(df: pd.DataFrame, st: pd.DataFrame) -> list[str]:
    rows = {r["label"]: r for r in st.to_dict("records")}
    if "nsb" not in rows:
        return ["No NSB runs: nothing to compare against."]
    nsb = rows["nsb"]
    lines: list[str] = []
    for label, h in rows.items():
        if label == "nsb":
            continue
        pr = paired(df, "nsb", label)
        lines.append(f"### NSB vs {label}")
        lines.append("")
        k, m = pr["only_b"], pr["only_a"]
        if h["success"] == nsb["success"] and k == m:
            verdict = f"{label} matches NSB on success rate"
        elif pr["p_value"] < 0.05:
            verdict = (
                f"{label} beats NSB on success rate"
                if k > m
                else f"NSB beats {label} on success rate"
            )
        else:
            better = label if k > m else "NSB"
            verdict = (
                f"{better} succeeds in more runs, but the difference is not significant "
                "at the 5 % level"
            )
        lines.append(
            f"- Success: {label} {h['success']}/{h['runs']} "
            f"({100 * h['success_rate']:.1f} %), NSB {nsb['success']}/{nsb['runs']} "
            f"({100 * nsb['success_rate']:.1f} %). On {pr['pairs']} paired runs (same scenario "
            f"and seed) both succeed in {pr['both']}, only {label} in {k}, only NSB in {m}, "
            f"neither in {pr['neither']} (two-sided sign test p = {pr['p_value']:.3g}): "
            f"{verdict}."
        )
        lines.append(
            f"- Speed limit (commanded > v_max + 1e-6 m/s): {label} {h['speed_violations']} "
            f"ticks in {h['speed_violation_runs']} runs, NSB {nsb['speed_violations']} ticks in "
            f"{nsb['speed_violation_runs']} runs."
        )
        lines.append(
            f"- Backward motion in TRANSPORT (> {BACKWARD_THRESHOLD} m/s): {label} "
            f"{h['backward_ticks']} ticks in {h['backward_runs']} runs (max "
            f"{_f(h['max_backward_speed_mps'], 3)} m/s), NSB {nsb['backward_ticks']} ticks in "
            f"{nsb['backward_runs']} runs (max {_f(nsb['max_backward_speed_mps'], 3)} m/s)."
        )
        lines.append(
            "- Merge time, median: "
            + _ratio_text(nsb["merge_us_median"], h["merge_us_median"], "NSB", label)
            + "; p95: "
            + _ratio_text(nsb["merge_us_p95"], h["merge_us_p95"], "NSB", label)
            + "."
        )
        if pr["both"]:
            lines.append(
                f"- Where both succeed ({pr['both']} pairs), median of {label} - NSB: time to "
                f"deliver {pr['time_to_deliver_s_diff']:+.1f} s ({label} faster in "
                f"{pr['time_to_deliver_s_b_lower']}), path {pr['path_length_m_diff']:+.1f} m "
                f"(shorter in {pr['path_length_m_b_lower']}), thrust energy "
                f"{pr['energy_J_diff']:+.0f} J (lower in {pr['energy_J_b_lower']})."
            )
        lines.append(
            f"- Inter-boat distance: below 8 m in {h['close_runs']} runs ({label}) vs "
            f"{nsb['close_runs']} (NSB); above 20 m in {h['far_runs']} vs {nsb['far_runs']}; "
            f"crossed in {h['crossed_runs']} vs {nsb['crossed_runs']}."
        )
        lines.append(
            f"- Set-based task switching per run (activations + deactivations, mean): {label} "
            f"{h['set_activations'] + h['set_deactivations']:.1f}, NSB "
            f"{nsb['set_activations'] + nsb['set_deactivations']:.1f}."
        )
        lines.append(
            f"- Solver: {h['solver_fallbacks']} fallback ticks in {h['solver_fallback_runs']} "
            f"runs, {h['solver_failures']} failure ticks in {h['solver_failure_runs']} runs "
            f"(NSB: {nsb['solver_failures']} failure ticks)."
        )
        lines.append("")
    return lines


def _failures(df: pd.DataFrame) -> list[str]:
    lines = ["## Why runs fail", ""]
    rows = []
    for label in group_labels(df):
        g = df[df["label"] == label]
        ok = _ok(g)
        unsucc = ok[~ok["success"].fillna(False)]
        cap = unsucc["captured"].fillna(False)
        rows.append(
            [
                label,
                str(len(unsucc)),
                str(int(unsucc["crossed"].fillna(False).sum())),
                str(int((~unsucc["captured"].fillna(False)).sum())),
                str(int((cap & ~unsucc["delivered"].fillna(False)).sum())),
                str(int((g["status"] == "timeout").sum())),
                str(int((g["status"] == "error").sum())),
                str(int((g["status"] == "crashed").sum())),
            ]
        )
    lines += _md(
        [
            "controller",
            "unsuccessful runs with a result",
            "crossed",
            "never captured",
            "captured, not delivered",
            "timeout",
            "error",
            "crashed",
        ],
        rows,
    )
    lines += [
        "",
        "The causes overlap: a run can be captured, delivered and crossed. Timeout, error and "
        "crashed runs have no result.",
    ]
    bad = df[df["status"] != "ok"]
    if len(bad):
        lines += ["", "Runs without a result (first 20):", ""]
        for r in bad.head(20).itertuples():
            lines.append(f"- `{r.scenario}` {r.label} seed {r.seed}: {r.status}: {r.reason}")
    lines.append("")
    return lines


# -------------------------------------------------------------------- figures
def _colors(labels: Sequence[str]) -> dict[str, str]:
    palette = ["tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:pink"]
    return {lab: palette[i % len(palette)] for i, lab in enumerate(labels)}


def _boxplots(df: pd.DataFrame, metrics: Sequence[str], path: Path) -> None:
    labels = group_labels(df)
    ok = _ok(df)
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    for ax, name in zip(axes.flat, metrics, strict=False):
        data = [ok[ok["label"] == lab][name].dropna().astype(float).to_numpy() for lab in labels]
        ax.boxplot([d if d.size else np.array([np.nan]) for d in data], tick_labels=labels)
        m = METRICS[name]
        ax.set_title(f"{name} [{m.unit}]", fontsize=9)
        ax.tick_params(axis="x", labelsize=8, rotation=15)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paths(df: pd.DataFrame, paths: pd.DataFrame, path: Path) -> None:
    labels = group_labels(df)
    fig, axes = plt.subplots(1, len(labels), figsize=(5.0 * len(labels), 5.0), squeeze=False)
    by_key = {k: g for k, g in paths.groupby("run_key")} if len(paths) else {}
    for ax, label in zip(axes.flat, labels, strict=True):
        g = df[df["label"] == label]
        for r in g.itertuples():
            p = by_key.get(r.run_key)
            if p is None:
                continue
            color = "tab:green" if r.success is not pd.NA and bool(r.success) else "tab:red"
            ax.plot(p["x_port"], p["y_port"], color=color, lw=0.5, alpha=0.35)
            ax.plot(p["x_starboard"], p["y_starboard"], color=color, lw=0.5, alpha=0.35)
        ax.set_title(f"{label}: green success, red not", fontsize=9)
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _success_vs(
    df: pd.DataFrame, column: str, edges: Sequence[float], xlabel: str, path: Path
) -> None:
    labels = group_labels(df)
    colors = _colors(labels)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    centers = [(a + b) / 2.0 for a, b in itertools.pairwise(edges)]
    counts: list[int] = []
    for label in labels:
        g = df[df["label"] == label]
        rates = []
        counts = []
        for lo, hi in itertools.pairwise(edges):
            sel = g[(g[column] >= lo) & (g[column] < hi + (1e-9 if hi == edges[-1] else 0.0))]
            rates.append(float(sel["success"].fillna(False).mean()) if len(sel) else math.nan)
            counts.append(len(sel))
        ax.plot(centers, [100 * r for r in rates], "o-", color=colors[label], label=label)
    for x, n in zip(centers, counts, strict=True):
        ax.annotate(f"n={n}", (x, -3.0), ha="center", fontsize=7, color="0.4")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success [%]")
    ax.set_ylim(-8, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _edges(values: pd.Series, lo: float, hi: float, bins: int) -> list[float]:
    top = max(hi, float(values.max()) if len(values) else hi)
    return [float(x) for x in np.linspace(lo, top, bins + 1)]


def write_report(
    df: pd.DataFrame,
    paths: pd.DataFrame,
    out: Path,
    metrics: Sequence[str] = DEFAULT_BOX_METRICS,
    title: str = "hqp-caging: NSB vs HQP",
    notes: Sequence[str] = (),
    figures: bool = True,
) -> Path:
    """Write ``report.md`` and the figures into ``out``; return the report's path.

    Args:
        df: the results table (:func:`hqp_caging.app.campaign.store.to_table`).
        paths: the path samples (:meth:`ResultStore.paths`).
        out: output directory (figures go to ``out/figures``).
        metrics: metrics drawn as box plots (validated by :func:`check_metrics`).
        title: the report's title.
        notes: extra lines under the title (command, machine, wall time).
        figures: draw the figures (False: tables only, faster).

    Raises:
        ConfigError: an unknown metric, or an empty table.
    """
    metrics = check_metrics(list(metrics))
    if not len(df):
        raise ConfigError("results", 0, "no runs to report on")
    figdir = Path(out) / "figures"
    if figures:
        figdir.mkdir(parents=True, exist_ok=True)
    st = summary_table(df)
    n_scn = df["scenario_hash"].nunique()
    seeds = sorted(int(s) for s in df["seed"].unique())
    lines = [f"# {title}", ""]
    lines += [f"- {n}" for n in notes]
    lines += [
        f"- {len(df)} runs: {n_scn} scenarios x {', '.join(group_labels(df))} x "
        f"{len(seeds)} seed(s) ({seeds[0]}..{seeds[-1]}); sources: "
        f"{', '.join(sorted(df['source'].unique()))}",
        f"- table identity (every column but wall-clock ones): `{identity_digest(df)}`",
        "",
    ]
    lines += _tables(st)
    lines += ["## Findings", ""]
    lines += _findings(df, st)
    lines += _failures(df)
    if not figures:
        path = Path(out) / "report.md"
        path.write_text("\n".join(lines))
        return path
    _boxplots(df, metrics, figdir / "boxplots.png")
    _paths(df, paths, figdir / "paths.png")
    _success_vs(
        df,
        "current_mps",
        _edges(df["current_mps"], 0.0, 0.2, 4),
        "current speed [m/s]",
        figdir / "success_vs_current.png",
    )
    _success_vs(
        df,
        "target_bearing_deg",
        [float(x) for x in np.linspace(0.0, 360.0, 9)],
        "target bearing from the formation heading [deg] (180 = behind)",
        figdir / "success_vs_bearing.png",
    )
    lines += ["## Figures", ""]
    lines += [
        "![box plots](figures/boxplots.png)",
        "",
        "![paths](figures/paths.png)",
        "",
        "![success vs current](figures/success_vs_current.png)",
        "",
        "![success vs bearing](figures/success_vs_bearing.png)",
        "",
    ]
    path = Path(out) / "report.md"
    path.write_text("\n".join(lines))
    return path
