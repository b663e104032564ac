"""Regenerate the paper's Figures 8-11 from the built-in Echo Park Lake scenario.

Runs the default mission with NSB and with HQP (same seed) and writes, for
each controller, ``paths.png``, ``barycenter_error.png``,
``orientation_error.png`` and ``distance.png`` into
``docs/figures/paper/<controller>/``, plus each run's ``summary.json``; prints
the key numbers (phase switch times, delivery, distance range, speeds).

Usage: ``python experiments/paper_figures.py [--seed S] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hqp_caging.mission import run_mission
from hqp_caging.report import _clean, write_figures
from hqp_caging.scenario import default_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/paper"))
    args = ap.parse_args()
    scn = default_scenario()
    for controller in ("nsb", "hqp"):
        res = run_mission(scn, controller=controller, seed=args.seed, progress=None)
        out = args.out / controller
        out.mkdir(parents=True, exist_ok=True)
        write_figures(res, out)
        (out / "summary.json").write_text(json.dumps(_clean(res.summary), indent=2) + "\n")
        s = res.summary
        switches = ", ".join(
            f"{t['state'].lower()} {t['t']:.0f} s"
            for t in s["transitions"]
            if t["vessel"] == "port"
        )
        print(
            f"{controller}: success={s['success']} ({switches}); distance "
            f"{s['min_distance_m']:.1f}-{s['max_distance_m']:.1f} m; max commanded speed "
            f"{s['max_speed_mps']:.2f} m/s; max backward {s['max_backward_speed_mps']:.2f} m/s; "
            f"max SOG {s['max_sog_mps']:.2f} m/s -> {out}/"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
