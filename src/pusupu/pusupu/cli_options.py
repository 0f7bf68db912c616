"""Command-line options and output shared by ``pusupu simulate`` and ``pusupu run``.

The scenario and controller choice (:func:`add_controller_arguments`, checked by
:func:`check_controller_arguments`), ``--set NODE.PARAM=VALUE`` (:func:`add_set_argument`;
its values are read by :func:`pusupu_bringup.graph_params.parse_sets` and
``parse_gain_sets``), the scenario argument resolved (:func:`scenario_argument`) and the
per-branch table both print (:func:`print_robot_table`). The choices and their checks
are the library's (:mod:`pusupu_sim.run_options`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from pusupu_scenarios.scenario_files import resolve, scenario_kind
from pusupu_sim.run_options import (DEFAULT_SCENARIO, FORCE_CONTROLLERS, POSITION_CONTROLLERS,  # noqa: F401
                                    check_noise_std, noise_std_limit_N)


def add_controller_arguments(parser) -> None:
    """``--scenario``, ``--position-controller``, ``--force-controller``,
    ``--load-cell-noise-std`` and ``--out``."""
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO,
                        help=f"a shipped scenario name or a path to a scenario YAML (default {DEFAULT_SCENARIO})")
    parser.add_argument("--position-controller", choices=POSITION_CONTROLLERS, default="imc",
                        help="controller of axes 1-5 in the PMAC role (default imc)")
    parser.add_argument("--force-controller", choices=FORCE_CONTROLLERS, default="fofpid",
                        help="controller of axis 6 in the DSP role (default fofpid)")
    parser.add_argument("--load-cell-noise-std", type=float, default=None, metavar="N",
                        help="Gaussian load-cell noise, 1 sigma [N] (overrides the scenario)")
    parser.add_argument("--out", default=None, help="write into this new or empty folder instead of runs/")


def add_set_argument(parser, help_text: str) -> None:
    """``--set NODE.PARAM=VALUE`` (repeatable; ``args.set`` is the list of entries)."""
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE", help=help_text)


def check_controller_arguments(args) -> None:
    """Refuse what :func:`add_controller_arguments` lets through but no run takes."""
    check_noise_std(args.load_cell_noise_std)


def scenario_argument(args) -> tuple[Path, str]:
    """``--scenario`` as a file and its kind (``robot``, ``single_axis``); InputError
    (exit 2) for a name that is no shipped scenario or file, or a file of no known kind."""
    path = resolve(args.scenario)
    kind, _ = scenario_kind(path)
    return path, kind


def print_robot_table(summary: dict, file=None) -> None:
    """The run's headline and its per-branch table (position errors, mean force error,
    peak force) from a robot summary."""
    file = sys.stdout if file is None else file     # at call time: the stream may have been replaced
    pe = summary["position_error_mm"]
    fe = summary["branch_force_error_N"]["mean_abs"]
    pk = summary["peak_branch_force_N"]
    print(f"scenario {summary['scenario']}: {summary['position_controller']} + {summary['force_controller']}, "
          f"{summary['duration_s']:.2f} s simulated, real-time factor {summary['real_time_factor']:.1f}", file=file)
    print(f"{'branch':>6} {'err min mm':>10} {'err max mm':>10} {'err rms mm':>10} {'E [N]':>8} {'peak [N]':>9}",
          file=file)
    for i in range(6):
        if i < len(pe["min"]):
            cols = f"{pe['min'][i]:10.3f} {pe['max'][i]:10.3f} {pe['rms'][i]:10.3f}"
        else:
            cols = f"{'(force)':>10} {'':>10} {'':>10}"
        print(f"{i + 1:>6} {cols} {fe[i]:8.2f} {pk[i]:9.1f}", file=file)
