"""Loading the simulator's compiled (numba) kernels, once per process.

Two kernels are compiled with numba (``cache=True``): the hull's RK4 step
(:func:`hqp_caging.sim.vessel.rk4_hull`) and the rope's implicit step
(:func:`hqp_caging.sim._rope_kernel.rope_substep`). numba compiles a kernel on
its first call and keeps the machine code in ``__pycache__`` next to the
source; a later process loads it (without numba's full context refresh:
:mod:`hqp_caging._jit`), a fresh install compiles it (seconds, once).
:func:`warm_up_once` makes
that first call at set-up time, when a vessel or a rope is built, so that it
never lands inside a simulated step.

It then freezes the garbage collector's view of every object alive at that
point (:func:`gc.freeze`): importing numba leaves tens of thousands of
long-lived compiler objects, and each full collection would rescan them; in
a real-time process (the MAVLink vehicle simulator at a speed-up) such a
pause reads as a lost autopilot link. Frozen objects are
still freed by reference counting; only reference cycles among them are
kept until the process ends.
"""

from __future__ import annotations

import gc
import logging
import time
from collections.abc import Callable

__all__ = ["settle_heap", "warm_up_once"]

log = logging.getLogger(__name__)
_done: set[str] = set()


def warm_up_once(name: str, call: Callable[[], object]) -> None:
    """Run ``call`` (a first call of kernel ``name``) unless done before, then freeze the heap.

    Args:
        name: the kernel's name (the key of "done before").
        call: calls the kernel once with arguments of the types the simulator uses.
    """
    if name in _done:
        return
    t0 = time.perf_counter()
    call()
    _done.add(name)
    settle_heap()
    log.debug("compiled kernel %s ready in %.3f s", name, time.perf_counter() - t0)


def settle_heap() -> None:
    """Keep the garbage collector from rescanning every object alive now (:func:`gc.freeze`).

    For a real-time process after its set-up (the boat node, the vehicle simulator):
    full collections then only look at objects made later.
    """
    gc.freeze()
