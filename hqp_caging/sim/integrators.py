"""Fixed-step explicit integrators, registered by name.

Every integrator advances ``x' = f(t, x)`` over one step ``h`` [s] and returns,
besides the new state, the slope at the start of the step and an estimate of
the slope at its end. The two slopes feed the cubic-Hermite dense output that
sensors faster than the dynamics step (the 100 Hz IMU) sample from
(:meth:`hqp_caging.sim.vessel.Vessel.dense`).

States are plain Python ``list[float]``: for a 3-DOF hull (six states) plain
float arithmetic is several times faster than numpy on this kind of machine.

Registry (:data:`INTEGRATORS`, looked up with :func:`get_integrator`):

* ``"euler"``: forward Euler, order 1 (for comparison only);
* ``"heun"``: Heun's method (explicit trapezoid), order 2;
* ``"rk4"``: classical Runge-Kutta, order 4 (the default everywhere).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

from hqp_caging.errors import ConfigError

__all__ = [
    "INTEGRATORS",
    "Derivative",
    "Integrator",
    "StepResult",
    "get_integrator",
]

#: Right-hand side ``f(t, x) -> x_dot`` of an ODE; ``t`` [s].
Derivative = Callable[[float, Sequence[float]], list[float]]
#: ``(x_new, slope_at_start, slope_at_end)`` returned by one step.
StepResult = tuple[list[float], list[float], list[float]]
#: One fixed step: ``step(f, t, x, h) -> StepResult``.
StepFunction = Callable[[Derivative, float, Sequence[float], float], StepResult]


class Integrator(NamedTuple):
    """A registered fixed-step method.

    Attributes:
        name: registry key.
        order: global order of accuracy.
        step: the step function ``step(f, t, x, h) -> (x_new, k_start, k_end)``.
    """

    name: str
    order: int
    step: StepFunction


def euler_step(f: Derivative, t: float, x: Sequence[float], h: float) -> StepResult:
    """One forward-Euler step of size ``h`` [s]; the end slope is taken equal to the start slope."""
    k1 = f(t, x)
    return [a + h * b for a, b in zip(x, k1, strict=True)], k1, k1


def heun_step(f: Derivative, t: float, x: Sequence[float], h: float) -> StepResult:
    """One Heun (explicit trapezoid) step of size ``h`` [s]."""
    k1 = f(t, x)
    k2 = f(t + h, [a + h * b for a, b in zip(x, k1, strict=True)])
    h2 = 0.5 * h
    return [a + h2 * (b + c) for a, b, c in zip(x, k1, k2, strict=True)], k1, k2


def rk4_step(f: Derivative, t: float, x: Sequence[float], h: float) -> StepResult:
    """One classical Runge-Kutta step of size ``h`` [s]; k4 serves as the end slope."""
    h2 = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + h2, [a + h2 * b for a, b in zip(x, k1, strict=True)])
    k3 = f(t + h2, [a + h2 * b for a, b in zip(x, k2, strict=True)])
    k4 = f(t + h, [a + h * b for a, b in zip(x, k3, strict=True)])
    h6 = h / 6.0
    x_new = [
        a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
    ]
    return x_new, k1, k4


#: Integrators by name.
INTEGRATORS: dict[str, Integrator] = {
    "euler": Integrator("euler", 1, euler_step),
    "heun": Integrator("heun", 2, heun_step),
    "rk4": Integrator("rk4", 4, rk4_step),
}


def get_integrator(name: str, field: str = "integrator") -> Integrator:
    """Look up a registered integrator.

    Args:
        name: registry key, e.g. ``"rk4"``.
        field: field name used in the error message.

    Raises:
        ConfigError: if ``name`` is not registered; the message lists the names that are.
    """
    try:
        return INTEGRATORS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            field, name, f"unknown integrator; available: {', '.join(sorted(INTEGRATORS))}"
        ) from None
