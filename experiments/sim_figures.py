"""Figures of the simulator and low-level controller: step response and 20/20 zig-zag.

* ``docs/figures/sim_step_response.png``: one boat with its sensors, estimator
  and low-level controller, commanded from rest to 1.5 m/s east, down to
  0.8 m/s at t = 40 s, then a 90 deg course step (0.8 m/s north) at t = 70 s;
  surge speed and heading (truth and estimate) against the commands.
* ``docs/figures/sim_zigzag.png``: the classic open-loop 20/20 zig-zag at full
  thrust from 1.5 m/s: rudder to +20 deg; when the heading has changed by
  +20 deg, rudder to -20 deg; and so on.

Prints the numbers quoted in docs/results.md (rise and settling times, overshoots).

Usage::

    PYTHONPATH=. python experiments/sim_figures.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from itertools import pairwise
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.lowlevel import LowLevelController
from hqp_caging.sim import Priority, Scheduler, Simulation, Vessel, World


def step_command(t: float) -> tuple[float, float]:
    """The step sequence: 1.5 m/s east, 0.8 m/s east from 40 s, 0.8 m/s north from 70 s."""
    if t < 40.0:
        return 1.5, 0.0
    if t < 70.0:
        return 0.8, 0.0
    return 0.0, 0.8


def settling(t: FloatArray, err: FloatArray, band: float, t0: float) -> float:
    """Time after ``t0`` from which |err| stays below ``band``."""
    mask = t >= t0
    tt, ee = t[mask], np.abs(err[mask])
    outside = np.nonzero(ee > band)[0]
    if outside.size == 0:
        return 0.0
    return float(tt[min(outside[-1] + 1, tt.size - 1)] - t0)


def _run_steps(perfect: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Truth, estimator and low-level series of the step sequence."""
    sim = Simulation(seed=1)
    boat = sim.add_boat(
        "boat", (0.0, 0.0, 0.0), perfect_state=perfect, controller=LowLevelController.factory()
    )

    def merger(t: float) -> tuple[float, float, float]:
        vx, vy = step_command(t)
        boat.command(t, vx, vy)
        return t, vx, vy

    sim.add_layer("merger", 1.0, merger, columns=("t", "vx", "vy"), priority=Priority.MISSION)
    sim.run(110.0)
    return (
        sim.series("boat.truth").array(),
        sim.series("boat.estimator").array(),
        sim.series("boat.lowlevel").array(),
    )


def _step_numbers(tr: FloatArray) -> dict[str, float]:
    t, psi, u = tr[:, 0], tr[:, 3], tr[:, 4]
    cmd = np.array([step_command(float(x)) for x in t])
    course = np.arctan2(cmd[:, 1], cmd[:, 0])
    herr = np.degrees(
        np.array([math.remainder(a - b, 2 * math.pi) for a, b in zip(course, psi, strict=True)])
    )
    first, second = t < 40.0, (t >= 40.0) & (t < 70.0)
    return {
        "surge 0->1.5 rise 10-90 % [s]": float(t[np.argmax(u >= 1.35)] - t[np.argmax(u >= 0.15)]),
        "surge 0->1.5 settle 2 % [s]": settling(t[first], (u[first] - 1.5) / 1.5, 0.02, 0.0),
        "surge 1.5->0.8 undershoot [m/s]": float(0.8 - u[second].min()),
        "surge 1.5->0.8 settle 5 % [s]": settling(t[second], (u[second] - 0.8) / 0.8, 0.05, 40.0),
        "heading 90 deg settle 5 deg [s]": settling(t, herr, 5.0, 70.0),
        "heading 90 deg settle 2 deg [s]": settling(t, herr, 2.0, 70.0),
        "heading 90 deg overshoot [deg]": float(max(0.0, -herr[t >= 70.0].min())),
    }


def step_response(out: Path) -> dict[str, float]:
    runs = {perfect: _run_steps(perfect) for perfect in (True, False)}
    numbers: dict[str, float] = {}
    for perfect, label in ((True, "perfect state"), (False, "sensors+estimator")):
        for key, value in _step_numbers(runs[perfect][0]).items():
            numbers[f"{key} ({label})"] = value
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    tr, _, ll = runs[True]
    trs, ests, _ = runs[False]
    t = tr[:, 0]
    cmd = np.array([step_command(float(x)) for x in t])
    ax1.plot(t, tr[:, 4], label="u, controller on the true state")
    ax1.plot(trs[:, 0], trs[:, 4], lw=1.0, label="u, controller on sensors + estimator")
    ax1.plot(ll[:, 0], ll[:, 5], "--", lw=1.0, label="speed reference |U| s(e) (true state)")
    ax1.plot(t, np.hypot(cmd[:, 0], cmd[:, 1]), ":", color="k", label="|U| commanded")
    ax1.set_ylabel("surge speed [m/s]")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(True, alpha=0.3)
    ax2.plot(t, np.degrees(tr[:, 3]), label="psi, true state")
    ax2.plot(trs[:, 0], np.degrees(trs[:, 3]), lw=1.0, label="psi, sensors + estimator")
    ax2.plot(ests[:, 0], np.degrees(ests[:, 3]), lw=0.8, alpha=0.7, label="psi estimate")
    ax2.plot(t, np.degrees(np.arctan2(cmd[:, 1], cmd[:, 0])), ":", color="k", label="course cmd")
    ax2.set_ylabel("heading, ENU [deg]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="upper left", fontsize=8)
    ax2.grid(True, alpha=0.3)
    fig.suptitle("QBoat-I low-level control: speed steps and a 90 deg course step")
    fig.tight_layout()
    fig.savefig(out / "sim_step_response.png", dpi=120)
    plt.close(fig)
    return numbers


def zigzag(out: Path, angle_deg: float = 20.0) -> dict[str, float]:
    vessel = Vessel("hull", nu=(1.5, 0.0, 0.0))
    vessel.motor_port = vessel.motor_starboard = 1.0
    world = World([vessel])
    sched = Scheduler(world)
    limit = math.radians(angle_deg)
    state = {"sign": 1.0}
    psi0 = vessel.eta[2]

    def controller(t: float) -> tuple[float, float, float, float, float]:
        change = math.remainder(vessel.eta[2] - psi0, 2 * math.pi)
        if state["sign"] > 0 and change >= limit:
            state["sign"] = -1.0
        elif state["sign"] < 0 and change <= -limit:
            state["sign"] = 1.0
        vessel.set_actuators(1.0, 1.0, state["sign"] * limit)
        return t, math.degrees(change), math.degrees(vessel.rudder), state["sign"], vessel.nu[0]

    sched.add_layer(
        "zigzag", 10.0, controller, columns=("t", "heading_change", "rudder", "sign", "u")
    )
    sched.run(80.0)
    z = sched.series("zigzag").array()
    t, h, d, sign, u = z[:, 0], z[:, 1], z[:, 2], z[:, 3], z[:, 4]
    # execute instants: the rudder command reverses; overshoot = extreme heading change
    # between two executes beyond the +-angle at which the rudder was reversed
    executes = np.nonzero(np.diff(sign) != 0)[0] + 1
    overs = [float(np.abs(h[a : b + 1]).max() - angle_deg) for a, b in pairwise(executes.tolist())]
    up = np.nonzero((h[:-1] < 0.0) & (h[1:] >= 0.0))[0]
    numbers = {
        "time to first execute [s]": float(t[executes[0]]),
        "first overshoot [deg]": overs[0],
        "second overshoot [deg]": overs[1],
        "period [s]": float(np.mean(np.diff(t[up]))),
        "mean surge speed after 20 s [m/s]": float(u[t > 20.0].mean()),
    }
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, h, label="heading change [deg]")
    ax.plot(t, d, "--", label="rudder angle [deg]")
    ax.axhline(angle_deg, color="k", lw=0.5)
    ax.axhline(-angle_deg, color="k", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("deg")
    ax.set_title(f"QBoat-I {angle_deg:.0f}/{angle_deg:.0f} zig-zag at full thrust from 1.5 m/s")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "sim_zigzag.png", dpi=120)
    plt.close(fig)
    return numbers


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, numbers in (
        ("step response", step_response(args.out)),
        ("zig-zag", zigzag(args.out)),
    ):
        print(name)
        for key, value in numbers.items():
            print(f"  {key:52s} {value:8.2f}")
    print(f"figures written to {args.out}/")


if __name__ == "__main__":
    main()
