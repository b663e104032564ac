"""Runs many ``hqp-caging`` command lines, each in its own forked process (test helper).

``python tests/app/cli_driver.py`` reads ``[{"id", "cwd", "args"}, ...]`` as JSON
on stdin and writes ``[{"id", "code", "stderr"}, ...]`` on stdout. The driver
imports the command line once; each case is a ``fork`` of it that changes to
its directory, runs :func:`hqp_caging.app.cli.main` exactly as
``python -m hqp_caging`` does (an uncaught exception prints its traceback and
exits 1), with stderr captured to a file, and exits with main's status. So
every case has its own process, exit status and stderr, without paying the
interpreter's and pydantic's start-up once per case.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import traceback
from typing import Any


def _child(cwd: str, args: list[str], err_path: str) -> None:
    from hqp_caging.app.cli import main

    code = 1
    try:
        os.chdir(cwd)
        err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(err, 2)
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        try:
            code = main(args)
        except SystemExit as exc:  # argparse: its message is already on stderr
            if isinstance(exc.code, int):
                code = exc.code
            elif exc.code is None:
                code = 0
            else:
                print(exc.code, file=sys.stderr)
                code = 1
        except BaseException:
            traceback.print_exc()
            code = 1
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def run_cases(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Fork one process per case; return each case's exit status and stderr."""
    # Load what the cases use once, so that the forks share it.
    import boats.commands
    import boats.rehearse  # noqa: F401
    import hqp_caging.app.cli
    import hqp_caging.app.scenario
    import hqp_caging.control.hqp.backends
    import hqp_caging.control.lowlevel  # noqa: F401

    out: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, case in enumerate(cases):
            err_path = os.path.join(tmp, f"{k}.err")
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                _child(str(case["cwd"]), [str(a) for a in case["args"]], err_path)
            _, status = os.waitpid(pid, 0)
            with open(err_path, errors="replace") as fh:
                stderr = fh.read()
            code = os.waitstatus_to_exitcode(status)
            out.append({"id": case["id"], "code": code, "stderr": stderr})
    return out


if __name__ == "__main__":
    json.dump(run_cases(json.load(sys.stdin)), sys.stdout)
