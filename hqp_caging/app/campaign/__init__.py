"""Study tools: scenario sets, campaigns on a local pool or a Dask cluster, comparison reports.

One role per module:

========================  ===================================================
``generators``            the paper's scenario and seeded sweeps (``GENERATORS``)
``metrics``               per-run metrics from a ``MissionResult`` (``METRICS``)
``runner``                one run: ``RunSpec``, its key, ``execute_run`` (never raises)
``executor``              ``LocalPoolExecutor`` and ``DaskExecutor`` behind ``Executor``
``store``                 journal, tidy table (Parquet, CSV), resume, identity digest
``campaign``              ``run_campaign``: skip finished runs, progress and ETA
``report``                Markdown report, findings and figures
``compare``               ``hqp-caging compare``: validate, plan, run, report
========================  ===================================================

Needs the ``campaign`` extra (pandas, pyarrow, dask[distributed]).
"""

from hqp_caging.app.campaign.campaign import CampaignStats, Progress, run_campaign
from hqp_caging.app.campaign.compare import CompareOptions, CompareOutcome, compare
from hqp_caging.app.campaign.executor import (
    DaskExecutor,
    Executor,
    LocalPoolExecutor,
    make_executor,
)
from hqp_caging.app.campaign.generators import GENERATORS, describe, generate, scenario_hash
from hqp_caging.app.campaign.metrics import METRICS, TIMING_COLUMNS, run_metrics
from hqp_caging.app.campaign.report import summary_table, write_report
from hqp_caging.app.campaign.runner import RunSpec, execute_run, plan_runs, run_key
from hqp_caging.app.campaign.store import COLUMNS, ResultStore, identity_digest, to_table

__all__ = [
    "COLUMNS",
    "GENERATORS",
    "METRICS",
    "TIMING_COLUMNS",
    "CampaignStats",
    "CompareOptions",
    "CompareOutcome",
    "DaskExecutor",
    "Executor",
    "LocalPoolExecutor",
    "Progress",
    "ResultStore",
    "RunSpec",
    "compare",
    "describe",
    "execute_run",
    "generate",
    "identity_digest",
    "make_executor",
    "plan_runs",
    "run_campaign",
    "run_key",
    "run_metrics",
    "scenario_hash",
    "summary_table",
    "to_table",
    "write_report",
]
