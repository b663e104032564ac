"""Cached numba kernels load without numba's context refresh, and still compile on a miss."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Modules that only numba's full context refresh imports (the lowering registries).
_REFRESH_ONLY = ("numba.np.arraymath", "scipy.linalg")
#: The last line of each child: which of them it imported (comma-separated).
_REPORT = f"\nprint(','.join(m for m in {_REFRESH_ONLY!r} if m in sys.modules))\n"


def _python(code: str, cwd: Path = ROOT) -> str:
    """stdout of ``code`` in a fresh interpreter that imports this checkout."""
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code) + _REPORT],
        capture_output=True,
        text=True,
        check=True,
        cwd=cwd,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    return out.stdout.strip()


def test_simulator_kernels_load_without_the_registries() -> None:
    """Once compiled, a new process runs a hull and a rope step without numba's registries."""
    code = """
        import sys
        from hqp_caging.sim import _rope_kernel, vessel
        vessel.warm_up()
        _rope_kernel.warm_up()
        coef = vessel.hull_coefficients(vessel.qboat_params())
        env = (0.0, 0.1, 0.0, 0.0, 0.0, 0.0, False, False)
        x, k1, k4 = vessel.rk4_hull(
            coef, env, 0.0, 0.0, 0.3, 1.0, 0.0, 0.1,
            (5.0, 6.0, 0.1), (5.0, 6.0, 0.1), (5.0, 6.0, 0.1), 0.1, vessel.NO_LOAD,
        )
        print(repr(x))
    """
    first = _python(code).splitlines()  # compiles on a fresh checkout
    second = _python(code).splitlines()
    assert second[0] == first[0]
    assert len(second) == 1, f"loaded by the refresh: {second[1:]}"


def test_a_cache_miss_still_compiles(tmp_path: Path) -> None:
    """A kernel without a cache compiles (numba refreshes itself), later loads lightly; same answer.

    (A kernel that calls numpy's reductions, unlike the simulator's, imports
    ``numba.np.arraymath`` when its cache is read: the pickled overloads live there.)
    """
    (tmp_path / "kern.py").write_text(
        textwrap.dedent(
            """
            from numba import njit

            from hqp_caging._jit import light_cache_load


            @njit(cache=True)
            def total(a):
                s = 0.0
                for x in a:
                    s += x * x
                return s + a.size


            light_cache_load(total)
            """
        )
    )
    code = """
        import sys
        sys.path.insert(0, ".")
        import numpy as np
        import kern
        print(repr(kern.total(np.arange(5.0))))
    """
    first = _python(code, cwd=tmp_path).splitlines()
    second = _python(code, cwd=tmp_path).splitlines()
    assert first[0] == second[0] == repr(30.0 + 5)
    assert len(first) == 2  # the miss compiled: the refresh ran
    assert len(second) == 1, f"loaded by the refresh: {second[1:]}"
