"""Deliveries, first-pass deliveries and re-plans on generated scenarios, per seed.

For each generator seed the script runs ``generate(GENERATOR, count, seed,
overrides)`` through ``run_mission`` one after the other (the runs of
``hqp-caging compare --generator GENERATOR --count N --generator-seed S
--controllers C --workers 1``: the same scenarios, mission seed 0, 120 s of
wall time per run) and prints per seed:

* ``success``: delivered runs (the object within the success radius at the
  first release);
* ``first pass``: delivered without a re-plan for a miss at the goal;
* ``misses`` / ``off path``: the port vessel's re-plans for a miss at the
  goal / for leaving the path, summed over the runs;

then the failures (seed, index, stop reason, miss and off-path re-plans) and
the medians over the successes of the time to deliver and of the speeds made
good on the approach and on the transport. ``--jsonl FILE`` writes one
line per run.

Usage: ``PYTHONPATH=. python experiments/sweep_misses.py [--generator sweep]
[--count 100] [--seeds 0,1,2] [--controller hqp]
[--set guidance.short_leg_max_turn_rad=1e9] [--only 0:26,2:89]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.runner import run_mission
from hqp_caging.mission.supervisor.guided import MISS_REASON


def _overrides(items: list[str]) -> dict[str, Any]:
    """``a.b=value`` items (JSON values, else strings) as a nested dictionary."""
    out: dict[str, Any] = {}
    for item in items:
        key, _, text = item.partition("=")
        try:
            value: Any = json.loads(text)
        except json.JSONDecodeError:
            value = text
        node = out
        *path, last = key.split(".")
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return out


def run_one(
    generator: str,
    count: int,
    seed: int,
    controller: str,
    overrides: dict[str, Any],
    only: set[tuple[int, int]] | None = None,
) -> list[dict[str, Any]]:
    """One row per scenario of the set (only the ``(seed, index)`` pairs in ``only``, if given)."""
    rows = []
    for i, scn in enumerate(generate(generator, count, seed, overrides or None)):
        if only is not None and (seed, i) not in only:
            continue
        s = run_mission(scn, controller=controller, progress=None, deadline_s=120.0).summary
        port = [p for p in (s.replans or []) if p.vessel == "port"]
        rows.append(
            {
                "seed": seed,
                "index": i,
                "success": s.success,
                "crossed": s.crossed,
                "stop": s.stop_reason,
                "deliver_s": s.time_to_deliver_s,
                "approach_mg": s.approach_made_good_mps,
                "transport_mg": s.transport_made_good_mps,
                "misses": sum(1 for p in port if p.reason.startswith(MISS_REASON)),
                "off_path": sum(1 for p in port if p.reason.startswith("off the path")),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generator", default="sweep")
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--seeds", default="0,1,2", help="generator seeds, comma-separated")
    ap.add_argument("--controller", default="hqp", choices=("hqp", "nsb"))
    ap.add_argument("--set", action="append", default=[], help="scenario override a.b=value")
    ap.add_argument("--jsonl", type=Path, default=None, help="write one line per run")
    ap.add_argument(
        "--only",
        default=None,
        help="run only these scenarios: SEED:INDEX pairs, comma-separated (e.g. 0:26,2:89)",
    )
    args = ap.parse_args(argv)
    overrides = _overrides(args.set)
    only = None
    if args.only:
        only = {(int(a), int(b)) for a, b in (x.split(":") for x in args.only.split(","))}
    rows: list[dict[str, Any]] = []
    for seed in (int(x) for x in args.seeds.split(",")):
        if only is not None and not any(s == seed for s, _ in only):
            continue
        part = run_one(args.generator, args.count, seed, args.controller, overrides, only)
        rows += part
        ok = [r for r in part if r["success"]]
        first = sum(1 for r in ok if r["misses"] == 0)
        print(
            f"seed {seed}: success {len(ok)}/{len(part)}, first pass {first}, "
            f"misses {sum(r['misses'] for r in part)}, "
            f"off path {sum(r['off_path'] for r in part)}, "
            f"crossed {sum(1 for r in part if r['crossed'])}",
            flush=True,
        )
    if args.jsonl is not None:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in rows))
    ok = [r for r in rows if r["success"]]
    print(f"total {len(ok)}/{len(rows)}", end="")
    if ok:
        print(
            f", median time to deliver {statistics.median(r['deliver_s'] for r in ok):.0f} s, "
            f"made good approach {statistics.median(r['approach_mg'] for r in ok):.2f} m/s, "
            f"transport {statistics.median(r['transport_mg'] for r in ok):.2f} m/s"
        )
    else:
        print()
    for r in rows:
        if not r["success"]:
            print(
                f"  failed: seed {r['seed']} #{r['index']}: {r['stop']} "
                f"(misses {r['misses']}, off path {r['off_path']}"
                + (", crossed)" if r["crossed"] else ")")
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
