import dataclasses
from pathlib import Path
from typing import Any

import distributed
import pandas as pd
import pytest

from hqp_caging.app.campaign.campaign import run_campaign
from hqp_caging.app.campaign.executor import DaskExecutor, Executor, LocalPoolExecutor
from hqp_caging.app.campaign.runner import RunSpec, execute_run
from hqp_caging.app.campaign.store import IDENTITY_COLUMNS, ResultStore, identity_digest
from tests.app.campaign import helpers


def _campaign(specs: list[RunSpec], out: Path, executor: Executor) -> pd.DataFrame:
    store = ResultStore(out)
    stats = run_campaign(specs, executor, store, timeout_s=60.0, progress=None)
    assert stats.executed == len(specs) and stats.statuses["ok"] == len(specs)
    return store.write_tables([s.key for s in specs])


def test_dask_cluster_gives_the_same_table_as_the_local_pool(
    short_specs: list[RunSpec], tmp_path: Path
) -> None:
    """The same campaign on a Dask cluster (by tcp:// address) and the local pool: same table."""
    with LocalPoolExecutor(workers=2) as pool:
        local = _campaign(short_specs, tmp_path / "local", pool)
    local_cluster: Any = distributed.LocalCluster  # untyped library
    with local_cluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",  # loopback only
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        with DaskExecutor(address, timeout_s=10.0) as ex:
            assert ex.slots == 2
            dask = _campaign(short_specs, tmp_path / "dask", ex)
    cols = list(IDENTITY_COLUMNS)
    pd.testing.assert_frame_equal(local[cols], dask[cols])
    assert identity_digest(local) == identity_digest(dask)
    assert len(local) == len(short_specs) and local["run_key"].is_unique
    assert not local["merge_us_median"].isna().any()  # timing present, but not in the identity


def test_a_worker_that_dies_is_recorded_as_crashed_and_the_rest_completes() -> None:
    """os._exit in one item: that item gets the crash result, every other item its result."""
    with LocalPoolExecutor(workers=2) as pool:
        out = sorted(pool.map_unordered(helpers.crash_on_two, list(range(6)), helpers.crashed))
    assert out == sorted([-2, 0, 10, 30, 40, 50])


def test_a_run_over_its_budget_is_recorded_as_timed_out(short_specs: list[RunSpec]) -> None:
    """execute_run with a tiny wall budget returns status timeout with the reason; no raise."""
    rec = execute_run(short_specs[0], timeout_s=1e-4)
    assert rec["row"]["status"] == "timeout"
    assert "timed out" in rec["row"]["reason"]
    assert rec["path"] is None


def test_a_run_that_raises_is_recorded_as_error(short_specs: list[RunSpec]) -> None:
    """A run whose mission raises (unknown backend) is an error row with the exception text."""
    bad = dataclasses.replace(short_specs[1], solver="no-such-solver")
    assert bad.controller == "hqp"
    rec = execute_run(bad, timeout_s=30.0)
    assert rec["row"]["status"] == "error"
    assert "no-such-solver" in rec["row"]["reason"]
    assert "\n" not in rec["row"]["reason"]


def test_unreachable_scheduler_is_a_config_error() -> None:
    """A scheduler nobody listens on raises ConfigError naming --scheduler, within the timeout."""
    from hqp_caging.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        DaskExecutor("tcp://127.0.0.1:9", timeout_s=1.0)
    assert err.value.field == "--scheduler"
