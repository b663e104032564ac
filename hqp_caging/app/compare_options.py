"""The options of a comparison campaign: the one source of ``hqp-caging compare``'s defaults.

Light on purpose (no pandas, no solver): the command line builds its parser
from these defaults before any campaign module is imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hqp_caging.control.merger import DEFAULT_BACKEND

__all__ = ["CONTROLLERS", "DEFAULT_BOX_METRICS", "CompareOptions"]

#: The task mergers a campaign can compare.
CONTROLLERS = ("nsb", "hqp")

#: Metrics drawn as box plots unless ``--metrics`` says otherwise.
DEFAULT_BOX_METRICS = (
    "time_to_deliver_s",
    "path_length_m",
    "energy_J",
    "min_distance_m",
    "max_distance_m",
    "final_goal_distance_m",
    "max_backward_speed_mps",
    "backward_ticks",
    "set_activations",
    "duration_s",
    "merge_us_median",
    "merge_us_p95",
)


@dataclass
class CompareOptions:
    """What to compare and where (the command line's options).

    Attributes:
        scenarios: scenario TOML files or directories of them.
        controllers: ``nsb`` and/or ``hqp``.
        solvers: HQP backends.
        seeds: number of seeds per scenario (0 .. seeds-1).
        out: output directory.
        generator: a generator name (:data:`~hqp_caging.app.campaign.generators.GENERATORS`).
        count: scenarios to generate (default per generator).
        generator_seed: seed of the generated set.
        duration_s: override of ``mission.duration_s`` for every scenario [s].
        rope: override of ``rope.enabled`` for every scenario (None: as given;
            False: the paper's rehearsal without rope and object).
        guidance: override of ``guidance.mode`` for every scenario (None: as
            given; ``"point"`` or ``"planned"``).
        scheduler: Dask scheduler address; None: the local pool.
        scheduler_timeout_s: time to wait for the scheduler [s].
        workers: local pool size (default: every core).
        timeout_s: wall-time budget per run [s].
        resume: require earlier results in ``out`` (they are resumed anyway).
        fresh: discard earlier results in ``out``.
        max_runs: stop after this many runs this session (the rest on resume).
        metrics: metrics drawn as box plots.
        figures: draw the report's figures.
        title: the report's title.
    """

    scenarios: Sequence[Path] = ()
    controllers: Sequence[str] = CONTROLLERS
    solvers: Sequence[str] = (DEFAULT_BACKEND,)
    seeds: int = 1
    out: Path = Path("out/compare")
    generator: str | None = None
    count: int | None = None
    generator_seed: int = 0
    duration_s: float | None = None
    rope: bool | None = None
    guidance: str | None = None
    scheduler: str | None = None
    scheduler_timeout_s: float = 10.0
    workers: int | None = None
    timeout_s: float = 120.0
    resume: bool = False
    fresh: bool = False
    max_runs: int | None = None
    metrics: Sequence[str] = DEFAULT_BOX_METRICS
    figures: bool = True
    title: str = "hqp-caging: NSB vs HQP"
