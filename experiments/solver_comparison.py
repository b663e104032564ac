"""Solver comparison: merge time and agreement of NSB and every HQP backend.

Runs the benchmark of ``hqp-caging bench`` and writes the Markdown table and
the JSON report to ``out/solver_comparison/``.

Usage: ``python experiments/solver_comparison.py [N_STATES] [SEED]``
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hqp_caging.app.bench import format_table, run_benchmark


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    out = Path("out/solver_comparison")
    out.mkdir(parents=True, exist_ok=True)
    report = run_benchmark(n, seed, progress=sys.stdout)
    table = format_table(report)
    (out / "table.md").write_text(table + "\n")
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(table)
    print(f"wrote {out}/table.md and {out}/report.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
