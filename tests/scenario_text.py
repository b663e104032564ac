"""Scenario files for tests: the two boats of the built-in start, a target and a goal."""

from __future__ import annotations


def scenario_toml(
    target: tuple[float, float] = (8.0, 40.0),
    goal: tuple[float, float] = (40.0, 75.0),
    extra: str = "",
) -> str:
    """A valid scenario's TOML: boats at x = -5 and 5 m facing north, ``target``, ``goal`` [m].

    ``extra`` (more tables) is appended as it is.
    """
    return (
        "[port]\nx = -5.0\ny = 0.0\nheading_deg = 0.0\n"
        "[starboard]\nx = 5.0\ny = 0.0\nheading_deg = 0.0\n"
        f"[target]\nx = {target[0]!r}\ny = {target[1]!r}\n"
        f"[goal]\nx = {goal[0]!r}\ny = {goal[1]!r}\n" + extra
    )
