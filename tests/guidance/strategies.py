"""Hypothesis strategies over poses, radii and paths."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from hqp_caging.guidance.path import Path, Pose

coords = st.floats(min_value=-60.0, max_value=60.0, allow_nan=False, allow_infinity=False)
headings = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
radii = st.floats(min_value=1.0, max_value=25.0, allow_nan=False)


@st.composite
def poses(draw: st.DrawFn) -> Pose:
    """A pose within 60 m of the origin, any heading."""
    return Pose(draw(coords), draw(coords), draw(headings))


@st.composite
def chained_paths(draw: st.DrawFn) -> Path:
    """A path of 1-5 straight or circular pieces (radius 2-30 m, length 0.5-40 m)."""
    pieces: list[tuple[float, float]] = []
    for _ in range(draw(st.integers(min_value=1, max_value=5))):
        kind = draw(st.sampled_from(["S", "L", "R"]))
        length = draw(st.floats(min_value=0.5, max_value=40.0))
        radius = draw(st.floats(min_value=2.0, max_value=30.0))
        kappa = {"S": 0.0, "L": 1.0 / radius, "R": -1.0 / radius}[kind]
        pieces.append((kappa, length))
    return Path.chain(draw(poses()), pieces)
