"""The ``pusupu`` console script of this venv, run as a user runs it (its own process):
for the checks where the process is what is tested (the installed script, start-up,
imports, exit codes, resource limits). Where it is not, run the command's main in
process: ``pusupu_testing.in_process.run_main``."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

#: the console script beside this venv's python
PUSUPU = str(Path(sys.executable).with_name("pusupu"))


def run_console(*args, runs: Path | str | None = None, timeout: float = 300,
                **kw) -> subprocess.CompletedProcess:
    """``pusupu ARGS`` (each as ``str``) in its own process with this environment
    (PUSUPU_RUNS=``runs`` when given), output captured as text; ``kw`` to subprocess.run
    (e.g. ``preexec_fn``)."""
    env = dict(os.environ) if runs is None else dict(os.environ, PUSUPU_RUNS=str(runs))
    return subprocess.run([PUSUPU, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env,
                          **kw)
