"""How well do the boats know where the towed object is? (numbers of ``tracking.py``).

Records the true object track of ``--missions`` sweep missions with the rope
(HQP, 900 s limit: approach, capture, transport, release), then replays
synthetic active-target reports on each track (1 Hz, ``--noise`` per axis,
0.3 s latency, seeded) through :class:`hqp_caging.mission.tracking.TargetTracker` for
several process noises and through a first-order smoother (what the agents
used before), and prints the position error at the 1 Hz merger ticks after the
first 20 s: RMS, 95th percentile and maximum [m].

Run: ``PYTHONPATH=. python experiments/tracker_study.py [--missions 12]``
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import numpy as np

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.runner import run_mission
from hqp_caging.mission.tracking import TargetTracker

Report = tuple[float, float, float, float]  # measurement time, x, y, arrival time
Estimator = Callable[[list[Report], np.ndarray], np.ndarray]


def smoother(tau_s: float) -> Estimator:
    """First-order smoother of time constant ``tau_s`` [s], fed on arrival."""

    def run(reports: list[Report], ticks: np.ndarray) -> np.ndarray:
        out, est, t_last, k = [], None, 0.0, 0
        for tk in ticks:
            while k < len(reports) and reports[k][3] <= tk:
                _, x, y, ta = reports[k]
                if est is None:
                    est = np.array([x, y])
                else:
                    a = 1.0 - math.exp(-(ta - t_last) / tau_s)
                    est = est + a * (np.array([x, y]) - est)
                t_last, k = ta, k + 1
            out.append(est if est is not None else np.full(2, np.nan))
        return np.array(out)

    return run


def tracker(accel_psd: float, noise_m: float) -> Estimator:
    """:class:`TargetTracker`, fed each report on arrival with its measurement time."""

    def run(reports: list[Report], ticks: np.ndarray) -> np.ndarray:
        trk, out, k = TargetTracker(noise_m=noise_m, accel_psd=accel_psd), [], 0
        for tk in ticks:
            while k < len(reports) and reports[k][3] <= tk:
                t, x, y, _ = reports[k]
                trk.update(x, y, t)
                k += 1
            out.append(trk.position(float(tk)) if trk.has_fix else (math.nan, math.nan))
        return np.array(out)

    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=12)
    ap.add_argument("--noise", type=float, default=1.0, help="report noise per axis [m]")
    args = ap.parse_args()
    scenarios = generate("sweep", args.missions, 0, overrides={"mission": {"duration_s": 900.0}})
    tracks = []
    for scn in scenarios:
        rope = run_mission(scn, controller="hqp", seed=0, progress=None).truth["rope"]
        tracks.append(rope[:, [0, 6, 7]])  # t, object_x, object_y
    rng = np.random.default_rng(1)
    estimators: dict[str, Estimator] = {"smoother tau = 2 s": smoother(2.0)}
    for q in (0.001, 0.003, 0.01, 0.03, 0.1):
        estimators[f"tracker q = {q} m^2/s^3"] = tracker(q, args.noise)
    errors: dict[str, list[np.ndarray]] = {name: [] for name in estimators}
    for tr in tracks:
        t = tr[:, 0]
        reports: list[Report] = []
        for tm in np.arange(0.5, t[-1] - 1.0, 1.0):
            i = int(np.searchsorted(t, tm))
            x, y = tr[i, 1:3] + rng.normal(0.0, args.noise, 2)
            reports.append((float(t[i]), float(x), float(y), float(t[i]) + 0.3))
        ticks = np.arange(1.0, t[-1], 1.0)
        truth = tr[np.searchsorted(t, ticks), 1:3]
        for name, est in estimators.items():
            errors[name].append(np.linalg.norm(est(reports, ticks) - truth, axis=1)[20:])
    print(
        f"{len(tracks)} sweep missions with rope (HQP), reports 1 Hz, {args.noise} m per axis, "
        "0.3 s latency; error at the 1 Hz ticks after 20 s"
    )
    print("| estimator | RMS [m] | 95th percentile [m] | max [m] |")
    print("|---|---:|---:|---:|")
    for name, errs in errors.items():
        e = np.concatenate(errs)
        print(
            f"| {name} | {np.sqrt(np.mean(e**2)):.2f} | {np.percentile(e, 95):.2f} | "
            f"{e.max():.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
