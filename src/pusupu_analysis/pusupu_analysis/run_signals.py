"""Signals (time series) and summary of a run folder, whichever engine wrote it.

``pusupu simulate`` saves ``signals.npz``; ``pusupu run`` keeps only the bag, whose
signals :func:`pusupu_analysis.results.read_run_bag` rebuilds (one pass, numpy columns). :func:`load_signals`
hides that difference: a caller (the report, an analysis script) depends on the signal
names below only, never on topics or files.

Names (SI units, one row per control step; a signal the run does not carry is absent,
never NaN-filled):

=============================  =======  ==================================================
``t_s``                        (n,)     sim time of each step [s]
``slider_reference_m``         (n, 6)   the planner's slider references [m]
``encoder_position_m``         (n, 6)   the encoders [m]
``position_error_m``           (n, 5)   following error of axes 1-5, reference - encoder [m]
``branch_force_N``             (n, 6)   simulated branch forces [N]
``branch_force_reference_N``   (n, 6)   the distributed force setpoints [N]
``load_cell_N``                (n,)     the load cell of branch 6 [N]
``speed_command_rad_s``        (n, 5)   PMAC speed commands [rad/s]
``torque_command_Nm``          (n,)     DSP torque command [N m]
``pose``                       (n, 6)   the platform's pose x, y, z [m], alpha, beta, gamma
                                        [rad] (a bag: from ``/pusupu/platform_pose``'s
                                        position and quaternion)
=============================  =======  ==================================================

``simulate`` runs also have the true ``slider_position_m``, ``motor_torque_Nm`` and
``constraint_torque_Nm``.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from pusupu_common.config import MAX_DEPTH
from pusupu_common.timebase import control_period_ns
from pusupu_common.validation import InputError

from pusupu_analysis.run_record import RunRecord


#: the largest summary.json read [bytes] (a 10-minute run's is about 20 kB)
MAX_SUMMARY_BYTES = 64 * 1024 * 1024


def load_summary(run_dir: str | Path) -> dict:
    """``summary.json`` of a run folder: a JSON object in UTF-8 of at most
    MAX_SUMMARY_BYTES, nested at most ``pusupu_common.config.MAX_DEPTH`` levels (the
    jobs write 5), or an InputError naming the file."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise InputError("run folder", str(run_dir), "a folder written by a pusupu job, holding summary.json")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SUMMARY_BYTES + 1)
    except OSError as exc:
        raise InputError("summary.json", str(path), f"a readable file ({exc.strerror})") from None
    if len(raw) > MAX_SUMMARY_BYTES:
        raise InputError("file size", f"more than {MAX_SUMMARY_BYTES} bytes",
                         f"a summary.json of at most {MAX_SUMMARY_BYTES} bytes", str(path))
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError("summary.json", str(path), f"UTF-8 JSON text (byte {exc.start} is not UTF-8)") from None
    except json.JSONDecodeError as exc:
        raise InputError("summary.json", str(path), f"valid JSON (it fails at line {exc.lineno})") from None
    except RecursionError:            # the decoder recurses once per level
        data = None
        depth = MAX_DEPTH + 1
    else:
        depth = _depth(data, MAX_DEPTH)
    if depth > MAX_DEPTH:
        raise InputError("nesting depth", f"more than {MAX_DEPTH} levels", f"at most {MAX_DEPTH} nested "
                         "objects or arrays", str(path))
    if not isinstance(data, dict):
        raise InputError("top level", type(data).__name__, "a JSON object of summary keys", str(path))
    return data


def _depth(value, limit: int) -> int:
    """How deep ``value`` nests lists and dicts (a scalar 0), counted level by level up to
    limit + 1 (no recursion)."""
    depth, level = 0, [value]
    while depth <= limit:
        containers = [v for v in level if isinstance(v, (dict, list))]
        if not containers:
            break
        depth += 1
        level = [c for v in containers for c in (v.values() if isinstance(v, dict) else v)]
    return depth


def _with_error(arrays: dict) -> dict:
    if "slider_reference_m" in arrays and "encoder_position_m" in arrays:
        # RunRecord's definition of the following error, not a second one
        arrays["position_error_m"] = RunRecord.position_error_m.fget(SimpleNamespace(**arrays))
    return arrays


def _from_bag(run_dir: Path, summary: dict) -> dict:
    # lazy: the bag readers (mcap, pusupu_bag), 0.42 s, which a simulate folder's signals and pusupu report --help skip
    from pusupu_analysis.results import RunContext, read_run_bag
    rate = summary.get("control_rate_hz")
    if not isinstance(rate, (int, float)) or rate <= 0:
        raise InputError("control_rate_hz of summary.json", rate, "the run's control rate [Hz] (> 0)",
                         str(run_dir / "summary.json"))
    ctx = RunContext(dt_ns=control_period_ns(rate), realtime=bool(summary.get("realtime_mode", False)))
    return _record_arrays(read_run_bag(run_dir / "bag", ctx, with_pose=True).record)


def _record_arrays(record) -> dict:
    return {k: v for k, v in vars(record).items() if isinstance(v, np.ndarray)}


def _cleaned(arrays: dict) -> dict[str, np.ndarray]:
    """As floats, without the signals that are all NaN, with the following error."""
    arrays = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
    arrays = {k: v for k, v in arrays.items() if v.size and not np.all(np.isnan(v))}
    return _with_error(arrays)


def load_bag_signals(bag_dir: str | Path) -> tuple[dict[str, np.ndarray], float]:
    """A bag folder on its own (no run folder around it): its signals as :func:`load_signals`
    gives them, read as a lockstep bag whose step period is that of its stamps
    (:func:`pusupu_analysis.results.read_run_bag` without a context), and its control rate [Hz]."""
    from pusupu_analysis.results import read_run_bag  # lazy: the bag readers, 0.42 s (see _from_bag)
    rb = read_run_bag(bag_dir, with_pose=True)
    return _cleaned(_record_arrays(rb.record)), 1e9 / rb.dt_ns


def load_signals(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The run's signals by name (see the module docstring): from ``signals.npz``
    (``simulate``) or the bag (``run``); signals that are all NaN (what a bag does not
    carry) are left out."""
    run_dir = Path(run_dir)
    if (run_dir / "signals.npz").is_file():
        with np.load(run_dir / "signals.npz") as npz:
            arrays = {k: npz[k] for k in npz.files}
    elif (run_dir / "bag").is_dir():
        arrays = _from_bag(run_dir, load_summary(run_dir))
    else:
        raise InputError("signals of run folder", str(run_dir),
                         "a run folder of pusupu simulate (signals.npz) or pusupu run (bag/)")
    return _cleaned(arrays)
