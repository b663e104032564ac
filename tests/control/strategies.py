"""Hypothesis strategies over formation states (the benchmark's generator)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from hqp_caging.app.bench import CATEGORIES, BenchState, make_state


@st.composite
def bench_states(draw: st.DrawFn, categories: tuple[str, ...] = tuple(CATEGORIES)) -> BenchState:
    """A random formation state of one of ``categories`` (seeded numpy draw)."""
    seed = draw(st.integers(min_value=0, max_value=2**32 - 1))
    category = draw(st.sampled_from(categories))
    return make_state(np.random.default_rng(seed), category)


positions = st.lists(
    st.floats(min_value=-100.0, max_value=100.0, allow_nan=False), min_size=4, max_size=4
).map(lambda xs: np.array(xs, dtype=float))
