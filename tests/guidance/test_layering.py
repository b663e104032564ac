"""The guidance layer sits between control and mission: it imports neither, nor sim or app."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import hqp_caging.guidance

PACKAGE = Path(hqp_caging.guidance.__file__).parent
#: What guidance may import from the project: the interfaces, the exception root,
#: the shared type aliases, the numba cache loader (rank 0, as for sim and control),
#: and itself.
ALLOWED = (
    "hqp_caging.interfaces",
    "hqp_caging.errors",
    "hqp_caging._types",
    "hqp_caging._jit",
    "hqp_caging.guidance",
)


def _project_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module is not None:
            names.add(node.module)
    return {n for n in names if n.split(".")[0] == "hqp_caging"}


def test_guidance_imports_only_lower_layers() -> None:
    """Every hqp_caging import in hqp_caging/guidance is interfaces, errors, _types, _jit or
    guidance."""
    for path in sorted(PACKAGE.glob("*.py")):
        for name in _project_imports(path):
            assert name.startswith(ALLOWED), f"{path.name} imports {name}"


def test_importing_guidance_loads_no_higher_layer() -> None:
    """A fresh interpreter that imports hqp_caging.guidance has no control, mission, sim or app."""
    code = (
        "import sys, hqp_caging.guidance\n"
        "bad = [m for m in sys.modules if m.split('.')[:2] in "
        "(['hqp_caging', 'control'], ['hqp_caging', 'mission'], ['hqp_caging', 'sim'], "
        "['hqp_caging', 'app'])]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == ""
