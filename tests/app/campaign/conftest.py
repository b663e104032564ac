"""Fixtures of the campaign tests: short missions, so a campaign takes seconds."""

from __future__ import annotations

import pytest

from hqp_caging.app.campaign.generators import generate
from hqp_caging.app.campaign.runner import RunSpec, plan_runs

#: Simulated time of the test missions [s]: about 0.1 s wall each.
SHORT_S = 30.0


@pytest.fixture(scope="session")
def short_specs() -> list[RunSpec]:
    """Eight short runs: 4 robustness scenarios x (nsb, hqp/daqp-hier) x 1 seed."""
    scns = generate("robustness", 4, seed=3, overrides={"mission": {"duration_s": SHORT_S}})
    return plan_runs([(s, "robustness") for s in scns], ["nsb", "hqp"], ["daqp-hier"], [0])
