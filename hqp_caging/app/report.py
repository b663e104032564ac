"""Mission outputs: summary.json, the per-tick time series, figures and the MCAP log.

Figures reproduce the paper's Figures 8-11 from a :class:`MissionResult`:

* ``paths.png``: the planned paths (planned guidance), obstacles and
  boundary, both vessels' true paths, the target's initial position
  (green) and the goal (blue), with the phase switches marked;
* ``barycenter_error.png``: |sigma_b,d - sigma_b| [m] over time;
* ``orientation_error.png``: wrap(sigma_o,d - sigma_o) [deg] over time;
* ``distance.png``: inter-vessel distance [m] with the collision (8 m),
  distance-task (14 m) and rope (20 m) lines.

matplotlib is imported only to draw. :class:`FigureWorker` draws in a child
process started before the mission, so that importing matplotlib and
rendering overlap the mission and the other outputs; with a second core, that
child draws half of the figures in a forked helper.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
from collections.abc import Collection, Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.app.results import MissionResult
from hqp_caging.errors import OutputError
from hqp_caging.interfaces.records import ROPE_RECORD_COLUMNS
from hqp_caging.mission.records import TICK_COLUMNS, Transition

__all__ = ["FIGURES", "FigureWorker", "mission_series", "write_figures", "write_outputs"]

FIGURES = ("paths.png", "barycenter_error.png", "orientation_error.png", "distance.png")
_ROPE_COLUMNS = ROPE_RECORD_COLUMNS[1:]
_PHASE_COLORS = {
    "OVERTAKE": "tab:orange",
    "TRANSPORT": "tab:purple",
    "RELEASE": "tab:blue",
    "EMERGENCY": "tab:red",
    "HOLD": "tab:gray",
}


def _json_default(x: object) -> object:
    if isinstance(x, float | np.floating) and not math.isfinite(float(x)):
        return None
    if isinstance(x, np.floating | np.integer | np.bool_):
        return x.item()
    raise TypeError(type(x).__name__)


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def mission_series(result: MissionResult) -> dict[str, FloatArray]:
    """Errors of the paper's figures on the true state, at the truth rate.

    The desired barycenter and formation angle are the port vessel's plan,
    held between its merger ticks.
    """
    port, stbd = result.truth["port"], result.truth["starboard"]
    n = min(len(port), len(stbd))
    port, stbd = port[:n], stbd[:n]
    t = port[:, 0]
    d = stbd[:, 1:3] - port[:, 1:3]
    sep = np.hypot(d[:, 0], d[:, 1])
    bary = 0.5 * (port[:, 1:3] + stbd[:, 1:3])
    angle = np.arctan2(d[:, 1], d[:, 0]) + np.pi / 2
    ticks = [r for r in result.ticks if r.vessel == "port"]
    tt = np.array([r.t for r in ticks])
    gx = np.array([r.goal_x for r in ticks])
    gy = np.array([r.goal_y for r in ticks])
    ga = np.array([r.goal_angle for r in ticks])
    idx = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, max(len(tt) - 1, 0))
    if len(tt) == 0:
        nan = np.full(n, np.nan)
        return {"t": t, "distance": sep, "barycenter_error": nan, "orientation_error": nan}
    bx, by, ba = gx[idx], gy[idx], ga[idx]
    berr = np.hypot(bx - bary[:, 0], by - bary[:, 1])
    oerr = np.degrees(np.angle(np.exp(1j * (ba - angle))))
    return {
        "t": t,
        "distance": sep,
        "barycenter_error": berr,
        "orientation_error": oerr,
        "bary_x": bary[:, 0],
        "bary_y": bary[:, 1],
    }


def _mark_phases(ax: Any, transitions: Sequence[Transition]) -> None:
    seen: set[str] = set()
    for tr in transitions:
        if tr.vessel != "port" or tr.state not in _PHASE_COLORS:
            continue
        label = tr.state if tr.state not in seen else None
        seen.add(tr.state)
        ax.axvline(tr.t, color=_PHASE_COLORS[tr.state], ls=":", lw=1, label=label)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_figures(
    result: MissionResult, out: Path, title: str = "", only: Collection[str] | None = None
) -> list[Path]:
    """Write the four figures (those of the file names :data:`FIGURES` in ``only``) into ``out``.

    Returns their paths, in the order of :data:`FIGURES`.
    """
    want = set(FIGURES if only is None else only)
    unknown = want - set(FIGURES)
    if unknown:
        raise OutputError("figures", f"unknown figures {sorted(unknown)}")
    plt = _pyplot()
    series = mission_series(result)
    paths: list[Path] = []
    tag = title or f"{result.summary.controller.upper()} - {result.scenario.name}"

    if "paths.png" in want:
        paths.append(_paths_figure(plt, result, series, out / "paths.png", tag))
    for name, ylabel, fname, fig_no in (
        ("barycenter_error", "barycenter error [m]", "barycenter_error.png", 9),
        ("orientation_error", "orientation error [deg]", "orientation_error.png", 10),
    ):
        if fname not in want:
            continue
        fig, ax = plt.subplots(figsize=(6.4, 3.2))
        ax.plot(series["t"], series[name], color="k", lw=1.2)
        _mark_phases(ax, result.transitions)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(
            f"{ylabel.split(' [')[0].capitalize()} (paper Fig. {fig_no}) - {tag}", fontsize=10
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        paths.append(_save(fig, out / fname))
    if "distance.png" in want:
        paths.append(_distance_figure(plt, result, series, out / "distance.png", tag))
    return paths


def _paths_figure(
    plt: Any, result: MissionResult, series: dict[str, Any], path: Path, tag: str
) -> Path:
    """The paths figure (paper Fig. 8) written to ``path``."""
    from matplotlib.patches import Circle

    scn = result.scenario
    target = scn.local(scn.target)
    goal = scn.local(scn.goal)
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    for role, color in (("port", "tab:red"), ("starboard", "tab:green")):
        arr = result.truth[role]
        ax.plot(arr[:, 1], arr[:, 2], color=color, lw=1.4, label=f"{role} vessel")
        ax.plot(arr[0, 1], arr[0, 2], "o", color=color, ms=4)
    ax.plot(series["bary_x"], series["bary_y"], color="0.5", lw=0.8, ls="--", label="barycenter")
    if "rope" in result.truth:
        rope = result.truth["rope"]
        cols = ("t", *_ROPE_COLUMNS)
        ox, oy = rope[:, cols.index("object_x")], rope[:, cols.index("object_y")]
        ax.plot(ox, oy, color="tab:orange", lw=1.4, label="object")
        nodes = result.truth["rope_nodes"]
        step = max(1, len(nodes) // 8)
        for k, row in enumerate(nodes[::step]):
            xy = row[1:].reshape(-1, 2)
            ax.plot(
                xy[:, 0],
                xy[:, 1],
                color="tab:brown",
                lw=0.7,
                alpha=0.6,
                label="rope (snapshots)" if k == 0 else None,
            )
    _draw_guidance(ax, result)
    ax.plot(*target, "o", color="green", ms=9, label="target (initial)")
    ax.add_patch(Circle(goal, scn.goal.radius_m, color="blue", alpha=0.15))
    ax.plot(*goal, "o", color="blue", ms=9, label="goal")
    for tr in result.transitions:
        if tr.vessel == "port" and tr.state in ("OVERTAKE", "TRANSPORT", "RELEASE"):
            k = int(np.searchsorted(series["t"], tr.t))
            k = min(k, len(series["t"]) - 1)
            ax.plot(series["bary_x"][k], series["bary_y"][k], "x", color="k", ms=7)
            ax.annotate(
                tr.state.lower(),
                (series["bary_x"][k], series["bary_y"][k]),
                fontsize=7,
                xytext=(4, 4),
                textcoords="offset points",
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_title(f"Paths (paper Fig. 8) - {tag}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def _distance_figure(
    plt: Any, result: MissionResult, series: dict[str, Any], path: Path, tag: str
) -> Path:
    """The inter-vessel distance figure (paper Fig. 11) written to ``path``."""
    scn = result.scenario
    sup = scn.supervisor
    fig, ax = plt.subplots(figsize=(6.4, 3.2))
    ax.plot(series["t"], series["distance"], color="k", lw=1.2, label="distance")
    ax.axhline(
        sup.distance_bound_m,
        color="green",
        lw=1,
        label=f"distance task ({sup.distance_bound_m:g} m)",
    )
    close = scn.guidance.params.transport_bound(sup.distance_bound_m)
    spans = _phase_spans(result, "TRANSPORT")
    if scn.guidance.mode == "planned" and close is not None and spans:
        ax.hlines(
            [close] * len(spans),
            [a for a, _ in spans],
            [b for _, b in spans],
            color="green",
            ls="--",
            lw=1,
            label=f"distance task in TRANSPORT ({close:g} m)",
        )
    ax.axhline(
        sup.collision_bound_m, color="red", lw=1, label=f"collision ({sup.collision_bound_m:g} m)"
    )
    ax.axhline(
        scn.rope.length_m, color="0.4", ls="--", lw=1, label=f"rope ({scn.rope.length_m:g} m)"
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("inter-vessel distance [m]")
    ax.set_title(f"Distance (paper Fig. 11) - {tag}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def _phase_spans(result: MissionResult, phase: str) -> list[tuple[float, float]]:
    """The port vessel's (start, end) times [s] in ``phase`` (the last one open to the end)."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for tr in result.transitions:
        if tr.vessel != "port":
            continue
        if tr.state == phase and start is None:
            start = tr.t
        elif tr.state != phase and start is not None:
            spans.append((start, tr.t))
            start = None
    if start is not None:
        spans.append((start, max(start, result.summary.duration_s)))
    return spans


def _draw_guidance(ax: Any, result: MissionResult) -> None:
    """The obstacles, the boundary and the port vessel's planned paths (the starboard's agree)."""
    from matplotlib.patches import Circle, Polygon

    scn = result.scenario
    for i, ob in enumerate(scn.obstacles):
        ax.add_patch(
            Circle(
                (ob.x, ob.y),
                ob.radius_m,
                color="0.3",
                alpha=0.5,
                label="obstacle" if i == 0 else None,
            )
        )
    if scn.boundary is not None:
        ax.add_patch(Polygon(scn.boundary.vertices, closed=True, fill=False, color="0.2", lw=1.2))
    drawn = [r for vessel, r in result.plans if vessel == "port" and r.points]
    for k, r in enumerate(drawn):
        xy = np.asarray(r.points, dtype=float)
        ax.plot(
            xy[:, 0],
            xy[:, 1],
            color="tab:purple",
            lw=1.0,
            ls=":" if r.replan else "-",
            alpha=0.8,
            label="planned path (dotted: re-plan)" if k == 0 else None,
        )


def _save(fig: Any, path: Path) -> Path:
    # Fixed margins: the figures' layout does not change from run to run.
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=0.7 / w, right=1 - 0.15 / w, bottom=0.5 / h, top=1 - 0.3 / h)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


#: How the figures are shared between two drawing processes (about equal drawing times).
_FIGURE_SHARES = (("paths.png", "barycenter_error.png"), ("orientation_error.png", "distance.png"))


def _draw_shared(result: MissionResult, out: Path) -> list[str]:
    """Draw the figures, half of them in a forked helper when there is a second core.

    Raises:
        OutputError: the helper failed.
    """
    if (os.cpu_count() or 1) < 2:
        return [str(p) for p in write_figures(result, out)]
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the helper: draw the second share, report, leave without cleanup
        os.close(read_fd)
        status = 0
        try:
            names = [str(p) for p in write_figures(result, out, only=_FIGURE_SHARES[1])]
            message = "\n".join(names)
        except Exception as exc:  # reported to the drawing process, which raises
            message, status = f"error: {type(exc).__name__}: {exc}", 1
        with os.fdopen(write_fd, "w") as fh:
            fh.write(message)
        os._exit(status)
    os.close(write_fd)
    try:
        mine = [str(p) for p in write_figures(result, out, only=_FIGURE_SHARES[0])]
    finally:
        with os.fdopen(read_fd) as fh:
            answer = fh.read()
        os.waitpid(pid, 0)
    if answer.startswith("error: ") or not answer:
        raise OutputError("figures", answer[len("error: ") :] or "the helper drew nothing")
    return mine + answer.split("\n")


def _draw_in_child(conn: Connection, parent_end: Connection) -> None:
    """Child of :class:`FigureWorker`: import matplotlib, then draw what the parent sends.

    ``parent_end`` (the parent's end of the pipe, inherited by the fork) is
    closed first, so that a parent that dies without a word (SIGKILL) ends
    the wait with EOF instead of leaving this process waiting for ever.
    """
    parent_end.close()
    try:
        _pyplot()
        try:
            job = conn.recv()
        except EOFError:  # the parent ended without a word
            return
        if job is None:
            return
        result, out = job
        conn.send(_draw_shared(result, out))
    except Exception as exc:  # reported to the parent, which raises
        conn.send(f"{type(exc).__name__}: {exc}")
    finally:
        conn.close()


class FigureWorker:
    """Draws the mission figures in a child process, started before they are needed.

    Start it before the mission (the child imports matplotlib meanwhile), hand
    it the result with :meth:`submit` and collect the paths with :meth:`paths`.
    Where ``fork`` is not available the figures are drawn in this process.
    """

    def __init__(self) -> None:
        self._conn: Connection | None = None
        self._proc: Any = None
        self._job: tuple[MissionResult, Path] | None = None
        if "fork" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("fork")
            parent, child = ctx.Pipe()
            self._proc = ctx.Process(target=_draw_in_child, args=(child, parent), daemon=True)
            self._proc.start()
            child.close()
            self._conn = parent

    def submit(self, result: MissionResult, out: Path) -> None:
        """Start drawing ``result``'s figures into ``out`` (an existing directory)."""
        self._job = (result, out)
        if self._conn is not None:
            self._conn.send(self._job)

    def paths(self) -> list[Path]:
        """Wait for the figures; their paths.

        Raises:
            OutputError: if drawing failed.
        """
        if self._job is None:
            raise OutputError("figures", "nothing was submitted")
        if self._conn is None:
            return write_figures(*self._job)
        answer = self._conn.recv()
        self._conn.close()
        self._proc.join()
        if isinstance(answer, str):
            raise OutputError("figures", answer)
        return [Path(p) for p in answer]

    def close(self) -> None:
        """Stop the child if nothing was submitted."""
        if self._conn is not None and self._job is None:
            self._conn.send(None)
            self._conn.close()
            self._proc.join()
            self._conn = None


def write_timeseries(result: MissionResult, path: Path) -> Path:
    """One CSV row per merger tick per vessel."""
    rows = result.ticks
    if not rows:
        path.write_text("")
        return path
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=TICK_COLUMNS)
        writer.writeheader()
        writer.writerows(row.as_dict() for row in rows)
    return path


def write_outputs(
    result: MissionResult,
    out: Path,
    figures: FigureWorker | None = None,
    mcap: bool = True,
) -> list[Path]:
    """Write ``summary.json``, ``timeseries.csv``, the figures and ``log.mcap`` into ``out``.

    With ``figures`` (started earlier), the figures are drawn by that worker
    while the other files are written. With ``mcap=False`` the log is left to
    whoever streamed it during the run. ``summary.json`` is written last and
    atomically (:func:`hqp_caging.app.logio.write_json_atomic`), so until every
    other file is complete it is absent or whatever marker the caller left
    there (see :class:`hqp_caging.app.outdir.StagedOutput`).
    """
    from hqp_caging.app.logio import write_json_atomic
    from hqp_caging.app.mcaplog import write_mcap

    out.mkdir(parents=True, exist_ok=True)
    if figures is not None:
        figures.submit(result, out)
    summary = out / "summary.json"
    written = [summary]
    written.append(write_timeseries(result, out / "timeseries.csv"))
    if mcap:
        written.append(write_mcap(result, out / "log.mcap"))
    written.extend(figures.paths() if figures is not None else write_figures(result, out))
    write_json_atomic(summary, _clean(result.summary.to_dict()), indent=2, default=_json_default)
    return written
