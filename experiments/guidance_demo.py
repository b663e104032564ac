"""Guidance figures: Dubins words, planned paths (with and without obstacles), line of sight.

Writes ``docs/figures/guidance/``:

* ``dubins_words.png``: the six words between two poses, the shortest bold;
* ``plan_mission.png``: the default scenario's start, object and goal: the
  approach path ending at the object on the heading towards the goal, then the
  transport path whose final leg follows the current;
* ``plan_obstacles.png``: paths round circular obstacles inside a lake's
  boundary, with the clearance corridor (the formation's half-width plus
  margin) and the obstacles' inflated rims;
* ``los.png``: a unicycle (forward only, rate-limited turns) and a point
  following the line-of-sight references from off-path starts, the
  cross-track error against time, and the speed profile along the path.

It prints each path's length, words and smallest clearance.

Usage: ``PYTHONPATH=. python experiments/guidance_demo.py [--out docs/figures/guidance]``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path as FsPath
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from hqp_caging._types import FloatArray
from hqp_caging.guidance import (
    Boundary,
    Circle,
    GuidanceConfig,
    LosFollower,
    Path,
    Pose,
    SpeedProfile,
    dubins_paths,
    goal_approach_heading,
    object_approach_heading,
    path_clearance,
    plan_best,
    plan_with,
)
from hqp_caging.interfaces.geometry import wrap_angle

CFG = GuidanceConfig()


def _draw_path(ax: Axes, path: Path, **kw: Any) -> None:
    pts = path.sample(0.2)
    ax.plot(pts[:, 0], pts[:, 1], **kw)


def _corridor(ax: Axes, path: Path, half_width: float, color: str) -> None:
    s = path.sample_s(0.5)
    left, right = [], []
    for v in s:
        x, y = path.point(float(v))
        h = path.heading(float(v))
        nx, ny = -math.sin(h), math.cos(h)
        left.append((x + half_width * nx, y + half_width * ny))
        right.append((x - half_width * nx, y - half_width * ny))
    poly = np.array(left + right[::-1])
    ax.fill(poly[:, 0], poly[:, 1], color=color, alpha=0.12, lw=0)


def _pose_arrow(ax: Axes, pose: Pose, color: str, length: float = 6.0) -> None:
    ax.annotate(
        "",
        xy=(pose.x + length * math.cos(pose.heading), pose.y + length * math.sin(pose.heading)),
        xytext=(pose.x, pose.y),
        arrowprops={"arrowstyle": "->", "color": color, "lw": 1.5},
    )


def _segments_label(path: Path) -> str:
    return " ".join(
        ("S" if s.straight else ("L" if s.curvature > 0 else "R")) + f"{s.length:.0f}"
        for s in path.segments
    )


def dubins_words(out: FsPath) -> None:
    a = Pose(0.0, 0.0, math.pi / 2)
    b = Pose(18.0, 6.0, -math.pi / 2)
    r = 6.0
    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    words = dubins_paths(a, b, r)
    colors = plt.get_cmap("tab10")
    for k, w in enumerate(words):
        style = {"lw": 3.0} if k == 0 else {"lw": 1.2, "ls": "--"}
        _draw_path(ax, w.path(), color=colors(k), label=f"{w.word} {w.length:.1f} m", **style)
        print(f"dubins {w.word}: {w.length:.2f} m")
    _pose_arrow(ax, a, "k")
    _pose_arrow(ax, b, "k")
    ax.set_title(f"Dubins words, R = {r:.0f} m (shortest bold)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    fig.tight_layout()
    fig.savefig(out / "dubins_words.png", dpi=110)
    plt.close(fig)


def plan_mission(out: FsPath) -> None:
    start = Pose(0.0, 0.0, math.pi / 2)  # barycenter of the boats at (-5, 0) and (5, 0)
    obj = (8.0, 40.0)
    goal = (40.0, 75.0)
    current = (0.05, 0.02)
    h_obj = object_approach_heading(obj, goal, math.atan2(obj[1], obj[0]))
    keep_clear = [Circle(obj[0], obj[1], 0.4)]
    approach = plan_best(
        CFG, start, obj, h_obj, final_leg_m=CFG.approach_leg_m, keep_clear_before_leg=keep_clear
    )
    preferred = plan_with(
        CFG, start, obj, h_obj, final_leg_m=CFG.approach_leg_m, keep_clear_before_leg=keep_clear
    )
    h_goal = goal_approach_heading(goal, obj, current, CFG.current_threshold_mps)
    transport = plan_best(CFG, approach.path.end, goal, h_goal)
    fig, ax = plt.subplots(figsize=(7.0, 7.0))
    _draw_path(
        ax,
        preferred.path,
        color="tab:blue",
        lw=1.0,
        ls=":",
        label=f"approach on exactly {math.degrees(h_obj):.0f} deg: {preferred.path.length:.0f} m",
    )
    print(
        f"approach on the bearing to the goal: {preferred.path.length:.1f} m; chosen heading "
        f"{math.degrees(approach.approach_heading):.0f} deg: {approach.path.length:.1f} m"
    )
    for p, color, name in ((approach.path, "tab:blue", "approach"),
                           (transport.path, "tab:green", "transport")):  # fmt: skip
        _corridor(ax, p, CFG.formation_half_width_m, color)
        _draw_path(ax, p, color=color, lw=2.0, label=f"{name}: {_segments_label(p)}")
        leg = p.segments[-1]
        pts = Path([leg]).sample(0.5)
        ax.plot(pts[:, 0], pts[:, 1], color=color, lw=4.0, alpha=0.5)
        print(f"{name}: {p.length:.1f} m, {_segments_label(p)}, max curvature "
              f"{p.max_curvature:.4f} 1/m (bound {CFG.curvature_max:.4f})")  # fmt: skip
    ax.plot(*obj, "o", color="tab:orange", ms=8, label="object")
    ax.plot(*goal, "*", color="tab:red", ms=14, label="goal")
    ax.plot([-5.0, 5.0], [0.0, 0.0], "ks", ms=5, label="boats at the start")
    cn = math.hypot(*current)
    ax.annotate(
        "current",
        xy=(goal[0] - 25.0 + 12.0 * current[0] / cn, goal[1] + 12.0 + 12.0 * current[1] / cn),
        xytext=(goal[0] - 25.0, goal[1] + 12.0),
        arrowprops={"arrowstyle": "->", "color": "tab:cyan", "lw": 2.0},
        color="tab:cyan",
    )
    ax.set_title(
        f"Approach leading on towards the goal, final leg with the current\n"
        f"R = {CFG.turning_radius_m:.0f} m, legs {CFG.approach_leg_m:.0f} m / "
        f"{CFG.final_leg_m:.0f} m (thick), corridor = formation half-width"
    )
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    fig.tight_layout()
    fig.savefig(out / "plan_mission.png", dpi=110)
    plt.close(fig)


def plan_obstacles(out: FsPath) -> None:
    lake = Boundary(((-40.0, -20.0), (60.0, -20.0), (60.0, 80.0), (130.0, 80.0),
                     (130.0, 150.0), (-40.0, 150.0)))  # fmt: skip
    obstacles = [Circle(0.0, 45.0, 5.0), Circle(25.0, 95.0, 7.0), Circle(-15.0, 110.0, 4.0)]
    start = Pose(0.0, 0.0, math.pi / 2)
    goals = [((0.0, 135.0), math.pi / 2, "tab:blue"), ((110.0, 115.0), 0.0, "tab:green")]
    fig, ax = plt.subplots(figsize=(7.5, 7.0))
    v = np.array([*lake.vertices, lake.vertices[0]])
    ax.plot(v[:, 0], v[:, 1], "k-", lw=1.5, label="boundary")
    a = np.linspace(0.0, 2.0 * math.pi, 100)
    for c in obstacles:
        ax.fill(c.x + c.radius * np.cos(a), c.y + c.radius * np.sin(a), color="0.4")
        rho = c.radius + CFG.clearance_m
        ax.plot(c.x + rho * np.cos(a), c.y + rho * np.sin(a), ":", color="0.4", lw=1.0)
    for goal, heading, color in goals:
        planned = plan_with(CFG, start, goal, heading, obstacles, lake)
        p = planned.path
        _corridor(ax, p, CFG.clearance_m, color)
        _draw_path(ax, p, color=color, lw=2.0, label=f"{p.length:.0f} m, {len(planned.vias)} via")
        for via in planned.vias:
            _pose_arrow(ax, via, color, 4.0)
        ax.plot(*goal, "*", color=color, ms=13)
        rep = path_clearance(p, obstacles, lake, step=0.05)
        print(
            f"obstacles, goal {goal}: {p.length:.1f} m, {_segments_label(p)}, smallest gap "
            f"{rep.gap:.2f} m ({rep.blocker}), need {CFG.clearance_m:.2f} m"
        )
    _pose_arrow(ax, start, "k")
    ax.set_title(
        f"Paths clear of obstacles and shore: clearance {CFG.clearance_m:.0f} m\n"
        f"(shaded corridor; dotted: rims inflated by it; arrows: via-poses)"
    )
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    fig.tight_layout()
    fig.savefig(out / "plan_obstacles.png", dpi=110)
    plt.close(fig)


def _fly(path: Path, start: Pose, unicycle: bool, seconds: float) -> tuple[FloatArray, FloatArray]:
    follower = LosFollower.from_config(path, CFG)
    x, y, psi = start.x, start.y, start.heading
    dt = 0.2
    track, errors = [], []
    for k in range(int(seconds / dt)):
        ref = follower.reference((x, y))
        track.append((x, y))
        errors.append((k * dt, ref.cross_track))
        if unicycle:
            turn = ref.course_rate + 0.5 * wrap_angle(ref.course - psi)
            psi += max(-0.08, min(0.08, turn)) * dt
            x += ref.speed * math.cos(psi) * dt
            y += ref.speed * math.sin(psi) * dt
        else:
            x += ref.velocity[0] * dt
            y += ref.velocity[1] * dt
    return np.array(track), np.array(errors)


def los(out: FsPath) -> None:
    path = plan_with(CFG, Pose(0.0, 0.0, math.pi / 2), (60.0, 40.0), -math.pi / 2).path
    fig, (ax, ax2, ax3) = plt.subplots(1, 3, figsize=(14.0, 5.0))
    _draw_path(ax, path, color="k", lw=2.0, label="path")
    starts = [
        (Pose(-12.0, 5.0, math.pi / 2), True, "unicycle, 12 m left"),
        (Pose(10.0, -5.0, 0.0), True, "unicycle, 10 m right, across"),
        (Pose(-8.0, 30.0, math.pi / 2), False, "point, 8 m left"),
    ]
    for k, (start, uni, label) in enumerate(starts):
        track, err = _fly(path, start, uni, 400.0)
        color = plt.get_cmap("tab10")(k)
        ax.plot(track[:, 0], track[:, 1], color=color, lw=1.2, label=label)
        ax2.plot(err[:, 0], err[:, 1], color=color, label=label)
        print(f"los {label}: |e| {abs(err[0, 1]):.1f} m -> {abs(err[-1, 1]):.3f} m")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Line of sight, Delta = {CFG.lookahead_m:.0f} m")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("cross-track error [m]")
    ax2.grid(alpha=0.3)
    ax2.set_title("cross-track error")
    prof = SpeedProfile.from_config(CFG)
    s = np.linspace(0.0, path.length + 10.0, 500)
    ax3.plot(s, [prof.speed(path.length - v) for v in s], "k-")
    ax3.axvline(path.length - CFG.final_leg_m, color="0.5", ls=":", label="final leg starts")
    ax3.axvline(path.length, color="tab:red", ls=":", label="goal")
    ax3.set_xlabel("arc length s [m]")
    ax3.set_ylabel("U [m/s]")
    ax3.set_title("speed profile")
    ax3.grid(alpha=0.3)
    ax3.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "los.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=FsPath, default=FsPath("docs/figures/guidance"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    dubins_words(args.out)
    plan_mission(args.out)
    plan_obstacles(args.out)
    los(args.out)
    print(f"figures in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
