"""Mutated input files never give a traceback: each reader either takes the file (the
mutation left it valid) or refuses it with an InputError, which the command line turns
into exit code 2 with a message naming the file.

One test per reader, each on a few hundred seeded mutations of valid files (values of
another type, keys dropped or added, bytes flipped, the file cut short, nesting deeper
than allowed, anchors and aliases), called in process:

* scenario YAML: what ``pusupu simulate`` reads before its run folder is made
  (``scenario_kind``, ``load_robot_scenario`` / ``single_axis.load_scenario``);
* a run folder's ``params.yaml``: ``results.context_from_run_folder`` (``pusupu analyze``);
* ``summary.json``: ``report.load_runs`` and, when it takes the file, ``report.render``
  (``pusupu report``).

A handful of the same mutations go through the ``pusupu`` console script as a user
runs it (the slow test at the end).
"""
from __future__ import annotations

import copy
import json
import math
import os
import random
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from pusupu_analysis import report

from pusupu_analysis import results

from pusupu_sim import single_axis
from pusupu_bringup.orchestrator import GraphRun
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_scenarios.scenario_files import scenario_dir, scenario_kind
from pusupu_common.validation import InputError
from pusupu_testing.commands import PUSUPU

CASES = 300

# values put in place of a value of the file
SWAPS = [None, True, False, 0, -1, 2.5, 1e308, -1e308, 10 ** 400, "text", "", "1e3", [], {}, [1, 2],
         {"k": 1}, [[[[1.0]]]], math.nan, math.inf, ["a", None]]
# "billion laughs": 9 levels of 9 aliases (4e8 values in 500 bytes)
LAUGHS = "".join(f"z{i}: &l{i} [" + ", ".join([f"*l{i - 1}" if i else "lol"] * 9) + "]\n" for i in range(9))


def paths(data, prefix=()) -> list[tuple]:
    """Every place in nested dicts and lists, as key/index tuples (the root excluded)."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        out.append(prefix + (k,))
        out += paths(v, prefix + (k,))
    return out


def replaced(data, where: tuple, value):
    data = copy.deepcopy(data)
    parent = data
    for k in where[:-1]:
        parent = parent[k]
    if value is KeyError:
        del parent[where[-1]]
    else:
        parent[where[-1]] = value
    return data


def mutations(base: dict, dump, rng: random.Random, n: int, yaml_text: bool):
    """``n`` (description, content) pairs: ``content`` str or bytes of a mutated ``base``."""
    text = dump(base)
    places = paths(base)
    kinds = ["swap", "swap", "swap", "drop", "add", "flip", "truncate", "deep"] + (["alias"] if yaml_text else [])
    for i in range(n):
        kind = kinds[i % len(kinds)]
        where = rng.choice(places)
        if kind == "swap":
            value = rng.choice(SWAPS)
            yield f"{kind} {where} = {str(value)[:20]}", dump(replaced(base, where, value))
        elif kind == "drop":
            yield f"{kind} {where}", dump(replaced(base, where, KeyError))
        elif kind == "add":
            parents = [p for p in places if isinstance(replaced(base, p, None) and _at(base, p), dict)]
            target = rng.choice(parents) if parents and rng.random() < 0.7 else ()
            yield f"{kind} under {target}", dump(_added(base, target, rng.choice(SWAPS)))
        elif kind == "flip":
            raw = bytearray(text.encode())
            for _ in range(rng.randint(1, 4)):
                raw[rng.randrange(len(raw))] = rng.randrange(256)
            yield f"{kind} bytes", bytes(raw)
        elif kind == "truncate":
            cut = rng.randrange(len(text))
            yield f"{kind} at {cut}", text.encode()[:cut]
        elif kind == "deep":
            levels = rng.choice([33, 200, 5000, 50_000])
            marker = "DEEP_MARKER"
            deep = "[" * levels + "1" + "]" * levels
            yield f"{kind} {levels} at {where}", dump(replaced(base, where, marker)).replace(
                json.dumps(marker) if not yaml_text else marker, deep, 1)
        else:                                  # alias
            marker = "ALIAS_MARKER"
            alias = rng.choice(["*l8", "*l3", "&self [*self]"])
            yield f"{kind} {alias} at {where}", LAUGHS + dump(replaced(base, where, marker)).replace(marker, alias, 1)


def _at(data, where):
    for k in where:
        data = data[k]
    return data


def _added(base, target, value):
    data = copy.deepcopy(base)
    _at(data, target)["no_such_key"] = value
    return data


def yaml_dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def json_dump(data) -> str:
    return json.dumps(data)


def write(path: Path, content) -> Path:
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


def check_all(cases, read) -> tuple[int, int]:
    """Call ``read(content)`` for every case; anything but a return or an InputError fails
    the test, naming the cases. Returns (taken, refused)."""
    taken = refused = 0
    broken = []
    for what, content in cases:
        try:
            read(content)
            taken += 1
        except InputError:
            refused += 1
        except BaseException as exc:          # noqa: BLE001 - what the test is there to catch
            if isinstance(exc, KeyboardInterrupt):
                raise
            broken.append(f"{what}: {type(exc).__name__}: {str(exc)[:200]}")
    assert not broken, f"{len(broken)} tracebacks:\n" + "\n".join(broken[:20])
    return taken, refused


# --------------------------------------------------------------------------- scenario YAML

def read_scenario(path: Path):
    """What ``pusupu simulate`` reads and checks before it makes its run folder."""
    kind, _ = scenario_kind(path)
    return load_robot_scenario(str(path)) if kind == "robot" else single_axis.load_scenario(path)


@pytest.mark.parametrize("name", ["tuning_waypoints", "dou_circle", "wen_axis_load_step"])
def test_mutated_scenarios_are_read_or_refused(tmp_path, name):
    base = yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())
    rng = random.Random(f"scenario-{name}")
    path = tmp_path / f"{name}.yaml"
    taken, refused = check_all(mutations(base, yaml_dump, rng, CASES // 3, yaml_text=True),
                               lambda content: read_scenario(write(path, content)))
    assert refused > taken > 0          # most mutations break the file, some leave it valid


# --------------------------------------------------------------------------- params.yaml

@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A run folder as pusupu run prepares it (params.yaml, config/), nothing started."""
    folder = tmp_path_factory.mktemp("prepared") / "run"
    GraphRun("tuning_waypoints", progress=False).prepare(out=str(folder))
    return folder


def test_mutated_params_yaml_is_read_or_refused(run_folder):
    params = run_folder / "params.yaml"
    original = params.read_text()
    base = yaml.safe_load(original)
    assert isinstance(results.context_from_run_folder(run_folder).node_params, dict)
    rng = random.Random("params")
    try:
        taken, refused = check_all(mutations(base, yaml_dump, rng, CASES, yaml_text=True),
                                   lambda content: results.context_from_run_folder(run_folder)
                                   if write(params, content) else None)
    finally:
        params.write_text(original)
    assert refused > taken > 0


# --------------------------------------------------------------------------- summary.json

def a_summary() -> dict:
    """A robot run's summary with the keys the report interprets, and Dou's example."""
    from pusupu_sim.dou_example import PAPER_PEAKS_N
    from pusupu_sim.simulate import PAPER
    rng = np.random.default_rng(0)
    six = lambda scale: (scale * rng.random(6)).tolist()       # noqa: E731
    return {"scenario": "dou_circle", "kind": "robot", "engine": "in_process", "position_controller": "imc",
            "force_controller": "fofpid", "redundant": True, "duration_s": 3.0, "control_rate_hz": 1000.0,
            "position_error_mm": {"min": six(-0.1)[:5], "max": six(0.1)[:5], "rms": six(0.05)[:5]},
            "branch_force_error_N": {"mean_abs": six(5.0)}, "peak_branch_force_N": six(300.0),
            "peak_branch_force_reference_N": six(300.0), "max_peak_branch_force_N": 299.0, "paper": PAPER,
            "fault": None, "timing": {"lateness_median_us": None, "ticks": 3000},
            "dou_example": {"peak_branch_force_N": {"wls": 329.7, "minimax": 329.6},
                            "paper_peak_branch_force_N": PAPER_PEAKS_N},
            "per_branch_peak_N": {"wls": six(330.0)}, "figures": ["branch_forces.png"]}


def test_mutated_summary_json_is_read_or_refused(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    base = a_summary()
    report.render(report.load_runs([write(folder / "summary.json", json_dump(base)).parent]))
    rng = random.Random("summary")
    cases = list(mutations(base, json_dump, rng, CASES, yaml_text=False))
    cases += [("a list", "[1, 2]"), ("a number", "5"), ("a string", '"x"'), ("null", "null"), ("empty", ""),
              ("NaN", '{"max_peak_branch_force_N": NaN}'), ("10^5 levels", "[" * 100_000 + "]" * 100_000)]
    taken, refused = check_all(cases, lambda content: report.render(report.load_runs(
        [write(folder / "summary.json", content).parent])))
    assert refused > taken > 0


# --------------------------------------------------------------------------- through the CLI

@pytest.mark.slow
def test_a_handful_through_the_console_script(tmp_path, run_folder):
    """A few of the mutations as a user meets them: exit 0 or 2, never a traceback; a
    refusal names the file."""
    import shutil
    env = dict(os.environ, PUSUPU_RUNS=str(tmp_path / "runs"))

    def pusupu(*args):
        return subprocess.run([PUSUPU, *map(str, args)], capture_output=True, text=True, timeout=600, env=env)

    def picks(base, dump, seed, yaml_text):
        kinds = {}
        for what, content in mutations(base, dump, random.Random(seed), 40, yaml_text):
            kinds.setdefault(what.split()[0], (what, content))
        return [kinds[k] for k in ("swap", "flip", "truncate", "deep", "alias") if k in kinds]

    scenario = yaml.safe_load((scenario_dir() / "tuning_waypoints.yaml").read_text())
    for k, (what, content) in enumerate(picks(scenario, yaml_dump, "cli-scenario", True)):
        path = write(tmp_path / f"s{k}.yaml", content)
        r = pusupu("simulate", "--scenario", path, "--out", tmp_path / f"sim{k}")
        assert r.returncode in (0, 2) and "Traceback" not in r.stderr, (what, r.stderr[-2000:])
        assert r.returncode == 0 or str(path) in r.stderr, (what, r.stderr)

    base = yaml.safe_load((run_folder / "params.yaml").read_text())
    for k, (what, content) in enumerate(picks(base, yaml_dump, "cli-params", True)):
        folder = tmp_path / f"run{k}"
        shutil.copytree(run_folder, folder)
        (folder / "bag").mkdir()
        (folder / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")    # no bag: exit 2
        write(folder / "params.yaml", content)
        r = pusupu("analyze", folder, "--out", tmp_path / f"an{k}", "--no-figures")
        assert r.returncode == 2 and "Traceback" not in r.stderr, (what, r.stderr[-2000:])
        assert not (tmp_path / f"an{k}").exists()

    for k, (what, content) in enumerate(picks(a_summary(), json_dump, "cli-summary", False)):
        folder = tmp_path / f"rep{k}"
        folder.mkdir()
        path = write(folder / "summary.json", content)
        r = pusupu("report", folder, "--out", tmp_path / f"rep{k}.html")
        assert r.returncode in (0, 2) and "Traceback" not in r.stderr, (what, r.stderr[-2000:])
        assert r.returncode == 0 or str(path) in r.stderr, (what, r.stderr)
