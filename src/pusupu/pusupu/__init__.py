"""The pusupu Python API (``import pusupu``: :mod:`pusupu.api`) and the ``pusupu`` command
(:mod:`pusupu.cli`), argparse over that API.

``pusupu.simulate(...)``, ``pusupu.run_graph(...)``, ``pusupu.LiveGraph(...)``, ... are the
names of :mod:`pusupu.api`, loaded on first use.
"""

from __future__ import annotations

import importlib
import importlib.util


def __getattr__(name: str):
    # lazy: pusupu.api loads the engine, the graph driver and the experiments (numba, scipy,
    # rclpy: ~9 s of imports, measured with -X importtime on a loaded machine); the command
    # imports this package too, and `pusupu analyze` must not load them (test_analyze.py's
    # import profile)
    if name.startswith("__"):
        raise AttributeError(name)
    if importlib.util.find_spec(f"{__name__}.{name}") is not None:      # a submodule (cli, commands, ...)
        return importlib.import_module(f"{__name__}.{name}")
    api = importlib.import_module("pusupu.api")
    try:
        return getattr(api, name)
    except AttributeError:
        raise AttributeError(f"module 'pusupu' has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(importlib.import_module("pusupu.api").__all__))
