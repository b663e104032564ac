"""The results of a campaign on disk: an append-only journal, the tidy table, resume.

Layout of an output directory:

* ``runs.jsonl``: the journal, one JSON record per finished run (row + path
  samples), appended and flushed as each run completes. It is the store of
  record: a killed campaign loses at most the runs in flight, and a partly
  written last line is ignored when the journal is read back.
* ``results.parquet`` and ``results.csv``: the tidy table, one row per run of
  the current campaign, sorted by scenario, controller, solver and seed
  (:data:`COLUMNS` in order). Wall-clock columns
  (:data:`~hqp_caging.app.campaign.metrics.TIMING_COLUMNS`) are kept apart from the
  table's identity: :func:`identity_digest` hashes every other column, so two
  runs of the same campaign give the same digest.
* ``paths.parquet``: both boats' true paths every 2 s, long format (for the
  path figure).

Resume: a run whose key (:func:`~hqp_caging.app.campaign.runner.run_key`) is in
the journal is not run again. A journal missing but a ``results.parquet``
present (a copied directory) is imported from the table.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from hqp_caging.app.campaign.metrics import METRICS, TIMING_COLUMNS
from hqp_caging.app.campaign.runner import RunRecord

__all__ = [
    "COLUMNS",
    "IDENTITY_COLUMNS",
    "ResultStore",
    "identity_digest",
    "to_table",
]

_HEAD: dict[str, str] = {
    "run_key": "str",
    "scenario": "str",
    "scenario_hash": "str",
    "source": "str",
    "controller": "str",
    "solver": "str",
    "label": "str",
    "seed": "int",
    "target_bearing_deg": "float",
    "target_distance_m": "float",
    "start_distance_m": "float",
    "goal_distance_m": "float",
    "current_mps": "float",
    "current_dir_deg": "float",
    "wind_mps": "float",
    "wind_dir_deg": "float",
    "gps_noise_m": "float",
    "link_loss": "float",
    "link_latency_s": "float",
    "status": "str",
    "reason": "str",
    "stop_reason": "str",
}

#: Every column of the results table and its type, in order.
COLUMNS: dict[str, str] = {
    **_HEAD,
    **{m.name: m.kind for m in METRICS.values() if not m.timing},
    **{m.name: m.kind for m in METRICS.values() if m.timing},
    "worker": "str",
}
#: The columns that make a campaign's identity (everything but wall-clock columns).
IDENTITY_COLUMNS = tuple(c for c in COLUMNS if c not in TIMING_COLUMNS)
_SORT = ["scenario", "scenario_hash", "controller", "solver", "seed"]
_PANDAS_TYPES = {"str": "string", "int": "Int64", "float": "float64", "bool": "boolean"}
_PATH_COLUMNS = ("t", "x_port", "y_port", "x_starboard", "y_starboard")

JOURNAL = "runs.jsonl"
TABLE = "results.parquet"
CSV = "results.csv"
PATHS = "paths.parquet"


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_table(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    """The tidy table of ``rows``: every column of :data:`COLUMNS`, typed, sorted."""
    data = [{c: _clean(r.get(c)) for c in COLUMNS} for r in rows]
    df = pd.DataFrame(data, columns=list(COLUMNS))
    for col, kind in COLUMNS.items():
        df[col] = df[col].astype(_PANDAS_TYPES[kind])
    if len(df):
        df = df.sort_values(_SORT, kind="stable").reset_index(drop=True)
    return df


def identity_digest(table: pd.DataFrame) -> str:
    """SHA-256 (16 hex digits) of the table without its wall-clock columns.

    Floats are written with 17 significant digits, so equal digests mean
    equal values, bit for bit.
    """
    cols = [c for c in IDENTITY_COLUMNS if c in table.columns]
    text = table[cols].to_csv(index=False, float_format="%.17g", na_rep="NA")
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ResultStore:
    """The output directory of a campaign.

    Args:
        out: directory (created if missing).
        fresh: discard the results already there.
    """

    def __init__(self, out: Path, fresh: bool = False) -> None:
        self.out = Path(out)
        if fresh:
            for name in (JOURNAL, TABLE, CSV, PATHS, "report.md"):
                (self.out / name).unlink(missing_ok=True)
            shutil.rmtree(self.out / "figures", ignore_errors=True)
        self.out.mkdir(parents=True, exist_ok=True)
        self.records: dict[str, RunRecord] = {}
        self.skipped_lines = 0
        self._load()
        self._journal: TextIO | None = None

    @property
    def journal_path(self) -> Path:
        """Path of the journal."""
        return self.out / JOURNAL

    def has_results(self) -> bool:
        """True if the directory holds results of an earlier campaign."""
        return bool(self.records)

    def _load(self) -> None:
        path = self.journal_path
        if path.exists():
            with path.open() as fh:
                for line in fh:
                    try:
                        rec = json.loads(line)
                        key = rec["row"]["run_key"]
                    except (json.JSONDecodeError, KeyError, TypeError):
                        self.skipped_lines += 1  # a line cut short when the campaign died
                        continue
                    self.records[key] = rec
            return
        table = self.out / TABLE
        if table.exists():
            self._import(table)

    def _import(self, table: Path) -> None:
        df = pd.read_parquet(table)
        paths: dict[str, dict[str, list[float]]] = {}
        if (self.out / PATHS).exists():
            pdf = pd.read_parquet(self.out / PATHS)
            for key, grp in pdf.groupby("run_key"):
                paths[str(key)] = {c: grp[c].tolist() for c in _PATH_COLUMNS}
        for row in df.astype(object).where(df.notna(), None).to_dict("records"):
            key = str(row["run_key"])
            self.records[key] = {"row": row, "path": paths.get(key)}
        with self.journal_path.open("w") as fh:  # the journal is the store of record
            for rec in self.records.values():
                fh.write(json.dumps(rec, allow_nan=False) + "\n")

    def finished(self) -> set[str]:
        """Keys of the runs already recorded."""
        return set(self.records)

    def append(self, record: RunRecord) -> None:
        """Record a finished run: into memory and, flushed at once, the journal."""
        row = {k: _clean(v) for k, v in record["row"].items()}
        rec = {"row": row, "path": record.get("path")}
        self.records[str(row["run_key"])] = rec
        if self._journal is None:
            self._journal = self.journal_path.open("a")
        self._journal.write(json.dumps(rec, allow_nan=False) + "\n")
        self._journal.flush()

    def close(self) -> None:
        """Close the journal."""
        if self._journal is not None:
            self._journal.close()
            self._journal = None

    def table(self, keys: Sequence[str] | None = None) -> pd.DataFrame:
        """The tidy table of the runs ``keys`` (default: every recorded run)."""
        wanted = self.records if keys is None else {k: self.records[k] for k in keys}
        return to_table(rec["row"] for rec in wanted.values())

    def paths(self, keys: Sequence[str] | None = None) -> pd.DataFrame:
        """Path samples, long format: run_key, t, x_port, y_port, x_starboard, y_starboard."""
        frames = []
        for key in keys if keys is not None else list(self.records):
            path = self.records[key].get("path")
            if path:
                frame = pd.DataFrame({c: path[c] for c in _PATH_COLUMNS})
                frame.insert(0, "run_key", key)
                frames.append(frame)
        if not frames:
            return pd.DataFrame(columns=["run_key", *_PATH_COLUMNS])
        return pd.concat(frames, ignore_index=True)

    def write_tables(self, keys: Sequence[str] | None = None) -> pd.DataFrame:
        """Write ``results.parquet``, ``results.csv`` and ``paths.parquet``; return the table."""
        df = self.table(keys)
        df.to_parquet(self.out / TABLE, index=False)
        df.to_csv(self.out / CSV, index=False)  # shortest round-trip floats
        self.paths(list(df["run_key"])).to_parquet(self.out / PATHS, index=False)
        return df
