"""Wen et al.'s single-axis tests (section III.B, Figs. 7-9), in process, no ROS.

One speed-mode drive (pusupu_plant_sim.drive) with its position controller
(pusupu_position_ctrl), no mechanism. Per control period k (docs/design.md §3.2 order): the
plant's slider position at t_k is measured, the controller computes the speed command
from the reference at t_k, and the drive integrates ``drive_substeps`` sub-steps to
t_k+1 with that command held; the load torque is evaluated at each sub-step's start.

Scenario files (config/scenarios/wen_axis_*.yaml) are loaded strictly: unknown,
missing or out-of-range keys raise InputError naming the file and the key.

Metrics (``SingleAxisResult.metrics``), with e = reference - slider position [m]:
  peak_error_m             max |e| over the whole run
  peak_error_after_event_m max |e| after the event (the load step time)
  settling_time_s          time from the event until |e| stays inside settling_band_m;
                           if it never does within the run, the time left in the run
                           (a lower bound) and ``settled`` is False
  steady_state_error_m     mean e over the last steady_window_s
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from pusupu_common.cli_help import help_texts
from pusupu_common.config import check_keys, read_yaml
from pusupu_common.validation import InputError, in_range, integer, one_of, positive
from pusupu_common.timebase import check_run_length
from pusupu_plant_sim.drive import DriveBank, load_drive_config
from pusupu_plant_sim.scenario_spec import MAX_INERTIA_KG_M2, MAX_LOAD_TORQUE_NM
from pusupu_position_ctrl import make_position_controller
from pusupu_scenarios.scenario_files import resolve

from pusupu_analysis import metrics as analysis

PKG = "pusupu_scenarios"
SCENARIOS = ("wen_axis_nominal", "wen_axis_load_step", "wen_axis_load_step_inertia")

_TOP = {"kind", "description", "duration_s", "drive_substeps", "reference", "drive", "disturbance", "metrics"}
_REF = {"quintic_move": {"kind", "start_m", "end_m", "t_start_s", "t_end_s"},
        "sine": {"kind", "offset_m", "amplitude_m", "frequency_hz"}}
_DRIVE = {"inertia_kg_m2", "current_limit_A"}
_DIST = {"load_torque_Nm", "load_step_time_s"}
_METRICS = {"settling_band_m", "steady_window_s"}
STROKE_M = 0.2  # references beyond +-0.2 m of slider travel are refused


def load_scenario(scenario: str | Path | Mapping) -> dict:
    """A validated single-axis scenario from a shipped name, a file path or a dict."""
    if isinstance(scenario, Mapping):
        data = dict(scenario)
        where = str(data.pop("_source", "scenario"))  # a dict from an earlier load_scenario
    else:
        path = resolve(str(scenario))
        data, where = read_yaml(path), str(path)
    if data.get("kind") != "single_axis":
        raise InputError("kind", data.get("kind", "missing"),
                         "'single_axis' (a robot scenario runs with pusupu simulate or pusupu run)", where)
    check_keys(data, _TOP, where=where)
    if not isinstance(data["description"], str):
        raise InputError("key 'description'", data["description"], "a string", where)
    dur = in_range("key 'duration_s'", data["duration_s"], 0.0, 60.0, where, low_open=True)
    integer("key 'drive_substeps'", data["drive_substeps"], 1, 100, where)

    ref = data["reference"]
    if not isinstance(ref, Mapping) or "kind" not in ref:
        raise InputError("key 'reference.kind'", "missing", "quintic_move or sine", where)
    kind = one_of("key 'reference.kind'", ref["kind"], list(_REF), where)
    check_keys(ref, _REF[kind], where=f"{where}: reference")
    if kind == "quintic_move":
        for k in ("start_m", "end_m"):
            in_range(f"key 'reference.{k}'", ref[k], -STROKE_M, STROKE_M, where)
        t0 = in_range("key 'reference.t_start_s'", ref["t_start_s"], 0.0, dur, where)
        in_range("key 'reference.t_end_s'", ref["t_end_s"], t0, dur, where, low_open=True)
    else:
        off = in_range("key 'reference.offset_m'", ref["offset_m"], -STROKE_M, STROKE_M, where)
        in_range("key 'reference.amplitude_m'", ref["amplitude_m"], 0.0, STROKE_M - abs(off), where)
        in_range("key 'reference.frequency_hz'", ref["frequency_hz"], 0.0, 50.0, where, low_open=True)

    drv = data["drive"]
    check_keys(drv, _DRIVE, where=f"{where}: drive")
    in_range("key 'drive.inertia_kg_m2'", drv["inertia_kg_m2"], 0.0, MAX_INERTIA_KG_M2, where, low_open=True)
    in_range("key 'drive.current_limit_A'", drv["current_limit_A"], 0.0, 1000.0, where, low_open=True)
    dist = data["disturbance"]
    check_keys(dist, _DIST, where=f"{where}: disturbance")
    in_range("key 'disturbance.load_torque_Nm'", dist["load_torque_Nm"], -MAX_LOAD_TORQUE_NM, MAX_LOAD_TORQUE_NM,
             where)
    in_range("key 'disturbance.load_step_time_s'", dist["load_step_time_s"], 0.0, dur, where, high_open=True)
    met = data["metrics"]
    check_keys(met, _METRICS, where=f"{where}: metrics")
    in_range("key 'metrics.settling_band_m'", met["settling_band_m"], 0.0, 0.01, where, low_open=True)
    in_range("key 'metrics.steady_window_s'", met["steady_window_s"], 0.0, dur, where, low_open=True)
    data["_source"] = where
    return data


def reference_m(ref: Mapping, t_s: np.ndarray) -> np.ndarray:
    """Slider position reference [m] at times ``t_s``."""
    if ref["kind"] == "sine":
        return ref["offset_m"] + ref["amplitude_m"] * np.sin(2.0 * np.pi * ref["frequency_hz"] * t_s)
    t0, t1 = ref["t_start_s"], ref["t_end_s"]
    u = np.clip((t_s - t0) / (t1 - t0), 0.0, 1.0)
    return ref["start_m"] + (ref["end_m"] - ref["start_m"]) * u ** 3 * (10.0 - 15.0 * u + 6.0 * u ** 2)


@dataclass
class SingleAxisResult:
    """Time series (at the control rate, sampled at t_k) and metrics of one run."""

    scenario: str
    position_controller: str
    t_s: np.ndarray
    ref_m: np.ndarray
    pos_m: np.ndarray
    error_m: np.ndarray
    speed_cmd_rad_s: np.ndarray
    current_A: np.ndarray
    metrics: dict


def compute_metrics(t_s: np.ndarray, error_m: np.ndarray, event_s: float, band_m: float,
                    steady_window_s: float) -> dict:
    """Metrics of the module docstring from an error series (settling: ``analysis.settling_time_s``)."""
    abs_e = np.abs(error_m)
    after = t_s >= event_s
    settling = analysis.settling_time_s(t_s, error_m, event_s, band_m)
    win = t_s >= t_s[-1] - steady_window_s
    return {"peak_error_m": float(abs_e.max()),
            "peak_error_after_event_m": float(abs_e[after].max()),
            "settling_time_s": settling if np.isfinite(settling) else None,
            "settled": bool(np.isfinite(settling)),
            "steady_state_error_m": float(error_m[win].mean())}


def run_single_axis(scenario: str | Path | Mapping, position_controller: str,
                    dt_s: float = 0.001) -> SingleAxisResult:
    """Run one Wen single-axis scenario with ``position_controller`` ("three_loop", "imc", ...)."""
    sc = load_scenario(scenario)
    dt_s = positive("dt_s", dt_s, "run_single_axis")
    check_run_length(sc["duration_s"], 1.0 / dt_s, sc["_source"], "duration_s at this dt_s")
    params, _ = load_drive_config()
    params = params.replace(inertia_kg_m2=sc["drive"]["inertia_kg_m2"],
                            current_limit_A=sc["drive"]["current_limit_A"])
    n_sub = int(sc["drive_substeps"])
    dt_sub = dt_s / n_sub
    drive = DriveBank([params], ["speed"], dt_sub)
    ctl = make_position_controller(position_controller, dt_s, n_axes=1)
    n = int(round(sc["duration_s"] / dt_s))
    t = np.arange(n) * dt_s
    start = time.perf_counter()
    ref = reference_m(sc["reference"], t)
    pos = np.empty(n)
    cmd = np.empty(n)
    cur = np.empty(n)
    load_val = float(sc["disturbance"]["load_torque_Nm"])
    t_step = float(sc["disturbance"]["load_step_time_s"])
    zero = np.zeros(1)
    loaded = np.array([load_val])
    for k in range(n):
        y = drive.nut_position_m
        pos[k] = y[0]
        cur[k] = drive.current_A[0]
        u = ctl.step(ref[k:k + 1], y)
        cmd[k] = u[0]
        for j in range(n_sub):
            drive.step(u, loaded if t[k] + j * dt_sub >= t_step - 1e-12 else zero)
    wall = time.perf_counter() - start
    err = ref - pos
    met = sc["metrics"]
    metrics = compute_metrics(t, err, t_step, met["settling_band_m"], met["steady_window_s"])
    metrics["wall_time_s"] = wall
    name = sc["_source"]
    return SingleAxisResult(Path(name).stem if name != "scenario" else name, position_controller,
                            t, ref, pos, err, cmd, cur, metrics)


def results_table(controllers=("three_loop", "imc"), scenarios=SCENARIOS, dt_s: float = 0.001) -> list[dict]:
    """Metrics rows for every scenario x controller."""
    rows = []
    for s in scenarios:
        for c in controllers:
            r = run_single_axis(s, c, dt_s)
            rows.append({"scenario": s, "controller": c, **r.metrics})
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the single-axis results table (python -m pusupu_sim.single_axis)."""
    texts = help_texts("""
        Wen et al.'s single-axis tests (section III.B, Figs. 7-9), in process, no ROS:
        one speed-mode drive under each position controller, a reference move, a load
        step and an inertia change. Prints a table of the peak, settling and
        steady-state errors.""",
                       ["python -m pusupu_sim.single_axis",
                        "python -m pusupu_sim.single_axis --controllers imc --dt 0.0005"])
    ap = argparse.ArgumentParser(prog="python -m pusupu_sim.single_axis", **texts)
    ap.add_argument("--controllers", default="three_loop,imc",
                    help="position controllers, comma-separated (default three_loop,imc)")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), metavar="NAME|PATH",
                    help="single-axis scenarios: shipped names or YAML paths (default: Wen's three)")
    ap.add_argument("--dt", type=float, default=0.001, help="control period [s] (default 0.001)")
    a = ap.parse_args(argv)
    try:
        controllers = tuple(a.controllers.split(","))
        scenarios = [load_scenario(s) for s in a.scenarios]     # every one checked before any run
        for sc in scenarios:
            check_run_length(sc["duration_s"], 1.0 / positive("--dt", a.dt), sc["_source"], "duration_s at this --dt")
        rows = []
        for name, sc in zip(a.scenarios, scenarios):
            rows += [dict(r, scenario=name) for r in results_table(controllers, [sc], dt_s=a.dt)]
    except InputError as exc:
        print(f"single_axis: error: {exc}", file=sys.stderr)
        return 2
    print(f"{'scenario':28s} {'controller':11s} {'peak err mm':>11s} {'peak after mm':>13s} "
          f"{'settle s':>9s} {'settled':>7s} {'ss err mm':>10s}")
    for r in rows:
        settle = f"{r['settling_time_s']:9.3f}" if r["settled"] else f"{'-':>9s}"
        print(f"{r['scenario']:28s} {r['controller']:11s} {r['peak_error_m'] * 1e3:11.4f} "
              f"{r['peak_error_after_event_m'] * 1e3:13.4f} {settle} "
              f"{str(r['settled']):>7s} {r['steady_state_error_m'] * 1e3:10.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
