"""``pusupu analyze``: a run's summary recomputed from its bag, as a user runs it.

The bags here are written from an in-process run with the project's recorder writer
(``pusupu_testing.inprocess_bag``: the topics, layouts and counts a graph run records), so
the numbers are known exactly: the bag carries the engine's floats. The graph runs
themselves (analyze equal to ``pusupu run``'s own summary) are in test_every_command.py
and test_bag_readers.py, which run the graph anyway.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
from functools import reduce
from pathlib import Path

import numpy as np
import pytest

from pusupu_testing.inprocess_bag import run_folder_around, tour_scenario, write_run_bag
from pusupu_testing.rosbags_rewrite import rewrite_with_rosbags
from pusupu_testing.close import assert_close
from pusupu_testing.in_process import run_main
from pusupu_testing.refusals import assert_process_refused, nothing_written
from pusupu_testing.commands import PUSUPU, run_console

from pusupu_analysis import metrics as analysis, results
from pusupu_analysis.analyze import DEFAULT_KEYS, LIVE_KEYS, RUN_FOLDER_KEYS
from pusupu_ros import lockstep as ls



def pusupu(*args, env_root: Path):
    """``pusupu ARGS`` through the console script, PUSUPU_RUNS=env_root."""
    return run_console(*args, runs=env_root)


def pusupu_here(*args, env_root: Path) -> subprocess.CompletedProcess:
    """The same through ``cli.main`` in this process: for the runs where what analyze
    reads and writes is tested, not the console script (that is
    test_analyze_a_bag_alone_gives_the_engines_numbers, the import profiles' and the
    first refusal's)."""
    from pusupu import cli
    return run_main(cli.main, list(args), env={"PUSUPU_RUNS": str(env_root)})


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Two bags of in-process runs (imc + fofpid, three_loop + pi) of a 1 s tour."""
    d = tmp_path_factory.mktemp("bags")
    sc = tour_scenario(d, 1.0)
    a = write_run_bag(sc, d / "a" / "bag", "imc", "fofpid")
    b = write_run_bag(sc, d / "b" / "bag", "three_loop", "pi")
    return {"dir": d, "scenario": sc, "a": (d / "a" / "bag", a["record"]), "b": (d / "b" / "bag", b["record"])}


def expected_numbers(rec) -> dict:
    """The summary's numbers straight from the engine's record (analysis module)."""
    return {"position_error_mm": analysis.position_error_mm(rec.position_error_m),
            "branch_force_error_N": {"mean_abs": analysis.mean_abs_force_error_N(rec.branch_force_N,
                                                                                 rec.branch_force_reference_N)},
            "peak_branch_force_N": analysis.peak_abs(rec.branch_force_N),
            "peak_branch_force_reference_N": analysis.peak_abs(rec.branch_force_reference_N),
            "max_peak_branch_force_N": float(np.max(np.abs(rec.branch_force_N))),
            "duration_s": float(rec.t_s[-1])}


def test_fast_path_equals_the_ros2_decoder_on_every_signal(made):
    bag, rec = made["a"]
    fast = results.read_run_bag(bag, with_pose=True)
    slow = results.read_run_bag(bag, with_pose=True, fast=False)
    n = len(rec.t_s)
    assert fast.n_steps == slow.n_steps == n and fast.dt_ns == 1_000_000
    assert all(fast.bag.fast[t] == n for t in results.SIGNAL_FIELDS)        # our bags: every message fast
    assert all(v == 0 for v in slow.bag.fast.values())
    assert set(fast.arrays) == set(slow.arrays)
    for k in fast.arrays:
        assert np.array_equal(fast.arrays[k], slow.arrays[k]), k
    assert np.array_equal(fast.record.branch_force_N, rec.branch_force_N)
    assert np.array_equal(fast.record.slider_reference_m, rec.slider_reference_m)
    assert np.array_equal(fast.record.torque_command_Nm, rec.torque_command_Nm)


def test_analyze_a_bag_alone_gives_the_engines_numbers(made, tmp_path):
    bag, rec = made["a"]
    out = tmp_path / "out"
    r = pusupu("analyze", bag, "--out", out, env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    for k, v in expected_numbers(rec).items():
        assert_close(s[k], v, k)
    assert s["steps"] == {"planned": len(rec.t_s), "in_bag": len(rec.t_s)}
    assert s["position_controller"] == "imc" and s["force_controller"] == "fofpid" and s["redundant"] is True
    assert s["control_rate_hz"] == 1000.0 and s["analyzed_from"]["context"] == "the bag alone"
    # the noise the plant started with, from its configured status
    from pusupu_scenarios.scenario import load_robot_scenario
    assert s["load_cell_noise_std_N"] == load_robot_scenario(str(made["scenario"])).plant_config.load_cell.noise_std_N
    assert all(c["published"] == c["recorded"] for c in s["topics"].values())
    assert not set(LIVE_KEYS) & set(s)
    assert not set(RUN_FOLDER_KEYS) & set(s) and s["kind"] == "robot"
    assert set(s["figures"]) == {"position_errors.png", "branch_forces.png", "branch_force_errors.png"}
    assert all((out / f).stat().st_size > 1000 for f in s["figures"])
    assert not any(p.name.endswith(".png") for p in bag.iterdir())          # the input is left alone


@pytest.mark.parametrize("rename", [False, True])
def test_a_bag_rosbags_wrote_gives_the_same_numbers(made, tmp_path, rename):
    bag, rec = made["a"]
    other = tmp_path / "rosbags_bag"
    rewrite_with_rosbags(bag, other, rename_joints=rename)
    mine = results.summary_from_run_bag(results.read_run_bag(bag), results.RunContext())
    rb = results.read_run_bag(other, require=True)
    # renamed joints: not the template's layout, so the ROS 2 decoder reads them
    assert rb.bag.fast[ls.TOPIC_JOINT_STATES] == (0 if rename else len(rec.t_s))
    out = tmp_path / "out"
    r = pusupu_here("analyze", other, "--out", out, "--no-figures", env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert "figures" not in s and not any(p.suffix == ".png" for p in out.iterdir())
    for k, v in expected_numbers(rec).items():
        assert_close(s[k], v, k)
    for k in mine:
        if k != "bag":
            assert_close(s[k], json.loads(json.dumps(mine[k])), k)


def test_comparison_table_of_two_runs(made, tmp_path):
    (a, ra), (b, rb) = made["a"], made["b"]
    out = tmp_path / "cmp"
    r = pusupu_here("analyze", a.parent, b, "--out", out, "--no-figures", env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "comparison.json").read_text())
    assert data["keys"] == list(DEFAULT_KEYS)
    assert data["columns"] == ([f"branch_force_error_N.mean_abs[{i}]" for i in range(1, 7)]
                               + [f"position_error_mm.rms[{i}]" for i in range(1, 6)] + ["max_peak_branch_force_N"])
    labels = [row["label"] for row in data["runs"]]
    assert labels == ["01-a", "02-bag"]
    for row, rec in zip(data["runs"], (ra, rb)):
        want = expected_numbers(rec)
        assert_close(row["values"]["branch_force_error_N.mean_abs"], want["branch_force_error_N"]["mean_abs"])
        assert_close(row["values"]["position_error_mm.rms"], want["position_error_mm"]["rms"])
        assert_close(row["values"]["max_peak_branch_force_N"], want["max_peak_branch_force_N"])
    md = (out / "comparison.md").read_text().splitlines()
    assert md[0].startswith("| run | branch_force_error_N.mean_abs[1] |") and len(md) == 4
    assert md[2].startswith("| 01-a | ") and f"{want['max_peak_branch_force_N']:.6g} |" in md[3]
    for label in labels:
        assert (out / label / "summary.json").is_file()
    # chosen keys
    out2 = tmp_path / "cmp2"
    r = pusupu_here("analyze", a, b, "--out", out2, "--no-figures", "--keys", "duration_s", "steps.in_bag",
               env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr
    assert json.loads((out2 / "comparison.json").read_text())["columns"] == ["duration_s", "steps.in_bag"]


def test_analyze_a_simulate_folder_recomputes_its_summary_and_figures(made, tmp_path):
    """``pusupu analyze`` of a ``pusupu simulate`` folder, the commands as a user types
    them (through ``cli.main`` in process: four processes made this a slow test): every
    key of the simulate summary but the live run's own (LIVE_KEYS) comes back, the
    numbers recomputed from signals.npz equal to the last bit or so, the same figures;
    alone and compared with a graph run's bag."""
    sim = tmp_path / "sim"
    r = pusupu_here("simulate", "--scenario", made["scenario"], "--position-controller", "three_loop",
                    "--force-controller", "pi", "--out", sim, env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr[-3000:]
    mine = json.loads((sim / "summary.json").read_text())
    out = tmp_path / "out"
    r = pusupu_here("analyze", sim, "--out", out, env_root=tmp_path / "runs")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert set(s) == set(mine) - set(LIVE_KEYS) | {"analyzed_from"}
    for k in set(mine) - set(LIVE_KEYS) - {"figures"}:
        assert_close(s[k], mine[k], k)
    assert s["figures"] == mine["figures"] and all((out / f).stat().st_size > 1000 for f in s["figures"])
    assert s["analyzed_from"]["signals"] == str(sim / "signals.npz")
    # the numbers really are recomputed: signals changed, numbers changed
    changed = tmp_path / "changed"
    changed.mkdir()
    (changed / "summary.json").write_bytes((sim / "summary.json").read_bytes())
    with np.load(sim / "signals.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["branch_force_N"] = arrays["branch_force_N"] + 1.0
    np.savez(changed / "signals.npz", **arrays)
    r = pusupu_here("analyze", changed, "--out", tmp_path / "out2", "--no-figures", env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr[-3000:]
    s2 = json.loads((tmp_path / "out2" / "summary.json").read_text())
    assert s2["max_peak_branch_force_N"] != mine["max_peak_branch_force_N"]
    # compared with the bag of the same scenario (another run: imc + fofpid)
    r = pusupu_here("analyze", sim, made["a"][0], "--out", tmp_path / "cmp", "--no-figures",
                    env_root=tmp_path / "runs")
    assert r.returncode == 0, r.stderr[-3000:]
    rows = json.loads((tmp_path / "cmp" / "comparison.json").read_text())["runs"]
    assert_close(rows[0]["values"]["max_peak_branch_force_N"], mine["max_peak_branch_force_N"])


def test_analyze_says_what_it_reads_of_other_folders(tmp_path, runs_root, capsys):
    """A single-axis simulate folder, or a folder with a summary and no signals: exit 2,
    the message names the three kinds of folder analyze reads. In process (a refusal
    before anything is read needs no process; the console script's refusals:
    test_bad_input_exits_2_and_writes_nothing), on a 2.5 s single-axis run, not 6 s: the folder's
    kind is what analyze refuses, not its length."""
    from pusupu import cli
    from pusupu_scenarios.scenario_files import scenario_dir
    import yaml
    data = yaml.safe_load((scenario_dir() / "wen_axis_nominal.yaml").read_text())
    data["duration_s"] = 2.5          # the shortest the reference (a step at 2 s) allows
    sc = tmp_path / "wen_axis_nominal.yaml"
    sc.write_text(yaml.safe_dump(data, sort_keys=False))
    sim, out = tmp_path / "axis", tmp_path / "out"
    assert cli.main(["simulate", "--scenario", str(sc), "--out", str(sim)]) == 0, capsys.readouterr().err
    assert json.loads((sim / "summary.json").read_text())["kind"] == "single_axis"
    assert_process_refused(pusupu_here("analyze", sim, "--out", out, env_root=runs_root), "kind of summary.json",
                           "single_axis")
    nothing_written(runs_root, out)
    (sim / "signals.npz").unlink()
    assert_process_refused(pusupu_here("analyze", sim, "--out", out, env_root=runs_root), "pusupu simulate folder",
                           "signals.npz", "bag/")
    nothing_written(runs_root, out)


def test_bad_input_exits_2_and_writes_nothing(made, tmp_path, runs_root):
    """The first refusal through the console script, the others in process (``cli.main``):
    each is refused before anything is written, so the process adds only its start-up."""
    bag, _ = made["a"]
    out = tmp_path / "out"
    assert_process_refused(pusupu("analyze", tmp_path / "nope", "--out", out, env_root=runs_root), "nope",
                           "does not exist")
    nothing_written(runs_root, out)
    # a folder without metadata.yaml
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(bag / "bag_0.mcap", bare / "bag_0.mcap")
    assert_process_refused(pusupu_here("analyze", bare, "--out", out, env_root=runs_root), "without metadata.yaml")
    nothing_written(runs_root, out)
    # a truncated bag (a copy cut short)
    cut = tmp_path / "cut"
    shutil.copytree(bag, cut)
    f = cut / "bag_0.mcap"
    f.write_bytes(f.read_bytes()[: f.stat().st_size * 2 // 3])
    assert_process_refused(pusupu_here("analyze", cut, "--out", out, env_root=runs_root), "damaged at byte",
                           "bag_0.mcap", "pusupu bag repair")
    nothing_written(runs_root, out)
    # a second path that is bad: nothing written for the first either
    assert_process_refused(pusupu_here("analyze", bag, cut, "--out", out, env_root=runs_root), "damaged at byte")
    nothing_written(runs_root, out)
    # an unknown key
    assert_process_refused(pusupu_here("analyze", bag, bag, "--keys", "no_such_key", "--out", out, env_root=runs_root),
                           "no_such_key", "max_peak_branch_force_N")
    nothing_written(runs_root, out)


@pytest.fixture(scope="module")
def run_folder(made, tmp_path_factory):
    """A run folder as pusupu run leaves it (params.yaml, config/) around bag a, linked."""
    return run_folder_around(made["a"][0], made["scenario"], tmp_path_factory.mktemp("run") / "run", link=True)


@pytest.mark.parametrize("case, old, new, words", [
    ("unknown_node", "plant:\n", "stranger:\n  ros__parameters:\n    x: 1\nplant:\n", ["node = 'stranger'"]),
    ("realtime_string", "realtime: false", "realtime: 'false'", ["'realtime' of node plant", "true or false"]),
    ("string_noise", "load_cell_noise_std_N: -1.0", "load_cell_noise_std_N: lots",
     ["'load_cell_noise_std_N' of node plant", "'lots'"]),
    ("nan_gain", "fofpid.k_p: ", "fofpid.k_p: .nan #", ["'fofpid.k_p' of node dsp", "nan"]),
    ("deep", "plant:\n", "deep: " + "[" * 50000 + "]" * 50000 + "\nplant:\n", ["nesting depth"]),
])
def test_a_bad_params_yaml_exits_2_naming_it(run_folder, tmp_path, capsys, case, old, new, words):
    """A run folder's params.yaml is checked by the nodes' schemas before anything is
    written (a string 'false' is not read as real time, a NaN gain left an empty --out)."""
    from pusupu import cli
    folder = tmp_path / "run"
    shutil.copytree(run_folder, folder, symlinks=True)
    params = folder / "params.yaml"
    assert old in params.read_text()
    params.write_text(params.read_text().replace(old, new, 1))
    out = tmp_path / "out"
    code = cli.main(["analyze", str(folder), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    for w in [str(params), *words]:
        assert w in err, (w, err)
    assert not out.exists()


def test_a_bag_without_the_needed_topics_names_them(made, tmp_path):
    """A bag with every topic but the dsp's command: refused, naming the topics the
    summary needs and those the bag has."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    bag, _ = made["a"]
    partial = tmp_path / "partial"
    with Reader(bag) as reader, Writer(partial, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest)
                 for c in reader.connections if c.topic != ls.TOPIC_DSP_COMMAND}
        for conn, t, data in reader.messages():
            if conn.id in conns:
                writer.write(conns[conn.id], t, data)
    root, out = tmp_path / "runs", tmp_path / "out"
    r = pusupu_here("analyze", partial, "--out", out, env_root=root)
    assert_process_refused(r, "missing /pusupu/dsp/command", "needs " + ", ".join(results.required_topics()),
                   "this bag has /clock")
    nothing_written(root, out)


def test_a_topic_of_another_type_is_refused(made, tmp_path):
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    bag, _ = made["a"]
    store = get_typestore(Stores.ROS2_JAZZY)
    odd = tmp_path / "odd"
    with Reader(bag) as reader, Writer(odd, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest)
                 for c in reader.connections if c.topic != ls.TOPIC_LOAD_CELL}
        wrong = writer.add_connection(ls.TOPIC_LOAD_CELL, "std_msgs/msg/Float64", typestore=store)
        for conn, t, data in reader.messages():
            if conn.id in conns:
                writer.write(conns[conn.id], t, data)
        writer.write(wrong, 0, store.serialize_cdr(store.types["std_msgs/msg/Float64"](data=1.0),
                                                   "std_msgs/msg/Float64"))
    root, out = tmp_path / "runs", tmp_path / "out"
    assert_process_refused(pusupu_here("analyze", odd, "--out", out, env_root=root), "type of topic /pusupu/load_cell",
                   "std_msgs/msg/Float64", "geometry_msgs/msg/WrenchStamped")
    nothing_written(root, out)


def reference_steps(path, dt_ns: int) -> dict:
    """The steps of a bag as the summary defines them, from the ROS 2 decoder's messages
    one by one: per topic the last message of each step k = stamp // dt in log-time
    order; the steps 0, 1, ... present on every lockstep topic."""
    import pusupu_bag as bag
    msgs = bag.read_bag(path)
    per_topic = {}
    for topic, fields in results.SIGNAL_FIELDS.items():
        rows = {}
        for _, m in msgs.get(topic, []):
            rows[ls.stamp_ns(m.header.stamp) // dt_ns] = {
                name: np.concatenate([np.ravel(np.asarray(reduce(getattr, p.split("."), m), dtype=float))
                                      for p in paths])
                for name, (paths, _) in fields.items()}
        per_topic[topic] = rows
    n = 0
    while all(n in rows for rows in per_topic.values()):
        n += 1
    return {name: np.array([per_topic[t][k][name] for k in range(n)]).reshape(n, -1)
            for t, fields in results.SIGNAL_FIELDS.items() for name in fields}


def test_steps_from_a_bag_out_of_order_with_repeats(made, tmp_path):
    """Messages out of log-time order, logged at other times than their stamps, a step
    sent twice (the later one counts) and a step missing on one topic: the columnar
    reader's steps equal the reference's, message by message."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    bag, rec = made["a"]
    odd = tmp_path / "odd"
    with Reader(bag) as reader, Writer(odd, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest)
                 for c in reader.connections}
        items = list(reader.messages())
        items.reverse()                                   # file order against log order
        for i, (conn, t, data) in enumerate(items):
            step = t // 1_000_000
            if conn.topic == ls.TOPIC_LOAD_CELL and step == 700:
                continue                                  # step 700 missing on the load cell
            writer.write(conns[conn.id], t + 12345, data)  # logged 12.345 us after its stamp
            if conn.topic == ls.TOPIC_JOINT_STATES and step == 10:   # a second step 10, logged later
                changed = bytearray(data)
                off = ls.template_of(ls.TOPIC_JOINT_STATES).field_offsets["effort"][0] + 5 * 8   # effort[5]
                changed[off:off + 8] = np.float64(-1234.5).tobytes()
                writer.write(conns[conn.id], t + 99999, bytes(changed))
    rb = results.read_run_bag(odd, results.RunContext(dt_ns=1_000_000))
    want = reference_steps(odd, 1_000_000)
    assert rb.n_steps == 700
    for name, v in want.items():
        assert np.array_equal(rb.arrays[name].reshape(len(v), -1), v), name
    assert rb.arrays["branch_force_N"][10, 5] == -1234.5


def imported_modules(importtime_stderr: str) -> set[str]:
    """The modules a process imported, from its ``PYTHONPROFILEIMPORTTIME`` lines
    (``import time: self [us] | cumulative | name``)."""
    return {line.rsplit("|", 1)[1].strip() for line in importtime_stderr.splitlines()
            if line.startswith("import time:") and line.count("|") == 2}


@pytest.mark.parametrize("form,figures", [("bag", False), ("bag", True), ("run folder", False),
                                          ("run folder", True)])
def test_analyze_imports_neither_numba_nor_scipy(made, tmp_path, form, figures):
    """The memory of ``pusupu analyze`` (README, Benchmarks): the console script loads only
    what reading a run back needs. A bag alone: not the engine's compiled kernels (numba,
    about 115 MB) or the controllers' scipy (about 75 MB). A run folder: its scenario is
    not built again (geometry, trajectory, plant: 160 MB with a JIT compile); the gains
    and parameters it adds import the controller packages (numba, scipy). Matplotlib
    only with the figures."""
    bag, _ = made["a"]
    if form == "run folder":
        bag = run_folder_around(bag, made["scenario"], tmp_path / "run")
    out = tmp_path / "out"
    r = subprocess.run([PUSUPU, "analyze", str(bag), "--out", str(out), "--figures" if figures else "--no-figures"],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PUSUPU_RUNS=str(tmp_path / "runs"), PYTHONPROFILEIMPORTTIME="1"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "summary.json").is_file()
    modules = imported_modules(r.stderr)
    top = {m.split(".")[0] for m in modules}
    assert {"pusupu_analysis", "numpy", "mcap"} <= top          # the profile lists what was imported
    building = {"pusupu_scenarios.scenario", "pusupu_dynamics.geometry", "pusupu_plant_sim.plant"}
    assert not modules & building, sorted(modules & building)
    if form == "bag":
        assert not top & {"numba", "scipy", "pusupu_plant_sim"}, sorted(top & {"numba", "scipy", "pusupu_plant_sim"})
    assert ("matplotlib" in top) == figures
    summary = json.loads((out / "summary.json").read_text())
    if form == "run folder":
        assert summary["analyzed_from"]["context"].startswith("run folder") and summary["scenario"] == "tour"
        assert summary["gains"] and summary["parameters_at_start"]["dsp"]["controller"] == "fofpid"
        assert set(RUN_FOLDER_KEYS) <= set(summary)


def test_a_plant_status_with_unmeasured_timing_gives_a_valid_summary(made, tmp_path):
    # a run killed early ends with the plant's last status sent before its first timed
    # tick: realtime.py says "nan" for the lateness; the summary must still be JSON
    from pusupu_common.runs import write_summary
    rb = results.read_run_bag(made["a"][0])
    ctx = results.RunContext(dt_ns=rb.dt_ns, realtime=False)
    status = {k: "nan" for k in ls.TIMING_KEYS_LOCKSTEP} | {"ticks": "250"}
    s = results.summary_from_run_bag(rb, ctx, plant_status=status)
    assert s["timing"]["round_trip_median_us"] is None and s["timing"]["ticks"] == 250
    assert json.loads(write_summary(tmp_path, s).read_text())["timing"]["round_trip_max_us"] is None


@pytest.mark.parametrize("realtime", [False, True])
def test_the_timing_keys_are_the_modes_own(made, realtime):
    """A lockstep summary has lockstep's timing keys only (no lateness, late ticks or
    lag, which mean nothing where the plant waits for every step), a real-time one real
    time's; each from the plant's final status."""
    rb = results.read_run_bag(made["a"][0])
    ctx = results.RunContext(dt_ns=rb.dt_ns, realtime=realtime)
    keys = ls.timing_keys(realtime)
    status = {k: str(i + 1) for i, k in enumerate(keys)} | {"lag_s": "-164.1", "lateness_max_us": "333227"}
    s = results.summary_from_run_bag(results.read_run_bag(made["a"][0], ctx), ctx, plant_status=status)
    extra = {"mode", "steps_with_pmac_command", "steps_with_dsp_command"}
    assert set(s["timing"]) == set(keys) | extra and s["timing"]["mode"] == ("realtime" if realtime else "lockstep")
    assert all(s["timing"][k] == (float(status[k]) if "." in status[k] else int(status[k])) for k in keys)
    if not realtime:
        assert not {"lag_s", "lateness_max_us", "late_ticks"} & set(s["timing"])
