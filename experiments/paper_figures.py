"""Regenerate the paper's Figures 8-11, and the same figures for the mission with the rope.

The paper's field experiment ran without the rope and with point guidance
(section VI): the built-in Echo Park Lake scenario with ``[rope] enabled =
false`` and ``[guidance] mode = "point"`` reproduces it (setting ``paper``).
The same scenario with the rope and the object shows the full caging
mission, with the paper's point guidance (``rope``) and with planned paths
(``planned``, the default of ``hqp-caging run``). For each setting and
controller (NSB, HQP, same seed) the script writes ``paths.png``,
``barycenter_error.png``, ``orientation_error.png``, ``distance.png`` and
``summary.json`` into ``docs/figures/<paper|rope|planned>/<controller>/``
and prints the key numbers.

Usage: ``python experiments/paper_figures.py [--seed S] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hqp_caging.app.report import _clean, write_figures
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import default_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = ap.parse_args()
    planned = default_scenario()
    point = planned.model_copy(
        update={"guidance": planned.guidance.model_copy(update={"mode": "point"})}
    )
    settings = (("paper", point.without_rope()), ("rope", point), ("planned", planned))
    for setting, scn in settings:
        for controller in ("nsb", "hqp"):
            res = run_mission(scn, controller=controller, seed=args.seed, progress=None)
            out = args.out / setting / controller
            out.mkdir(parents=True, exist_ok=True)
            write_figures(res, out)
            summary = _clean(res.summary.to_dict())
            (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            s = res.summary
            port = [t for t in s.transitions if t.vessel == "port"]
            switches = ", ".join(f"{t.state.lower()} {t.t:.0f} s" for t in port)
            extra = (
                f"; object {s.object.object_goal_distance_m:.1f} m from the goal, peak tension "
                f"{s.object.max_rope_tension_n:.1f} N"
                if s.object is not None
                else ""
            )
            print(
                f"{setting}/{controller}: success={s.success} ({switches}); distance "
                f"{s.min_distance_m:.1f}-{s.max_distance_m:.1f} m; max commanded speed "
                f"{s.max_speed_mps:.2f} m/s; max backward {s.max_backward_speed_mps:.2f} "
                f"m/s; max SOG {s.max_sog_mps:.2f} m/s{extra}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
