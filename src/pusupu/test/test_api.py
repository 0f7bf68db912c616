"""The Python API (``pusupu``, ``pusupu.api``) without ROS processes: scenarios given as a dict,
a path or a name; bad input refused with nothing written; the run's signals as arrays
and as a DataFrame, checked against the run folder's own files read independently.
(The graph side, LiveGraph and run_graph, and the examples: test/test_examples.py.)"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import pusupu.api as pusupu
from pusupu_scenarios.scenario_files import scenario_dir
from pusupu_common.validation import InputError

from pusupu_testing.scenarios import SHORT, SHORT_STEPS

# SHORT: 0.2 s of sim time, a few seconds in process
STEPS = SHORT_STEPS


@pytest.fixture(scope="module")
def dict_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "from_dict"
    return pusupu.simulate(SHORT, position_controller="three_loop", force_controller="pi", out=out, name="short",
                           set={"dsp.pi.ki_Nm_per_Ns": 1.5e-10})


def test_a_dict_scenario_runs_like_its_file(dict_run, tmp_path):
    r = dict_run
    assert r.ok and r.exit_code == 0 and r.fault is None and r.bag is None
    assert r.summary["scenario"] == "short" and r.summary["engine"] == "in_process"
    assert r.summary["force_controller"] == "pi" and r.summary["position_controller"] == "three_loop"
    # a float YAML 1.1 would read as a string if written as repr() gives it (1.5e-10)
    assert r.summary["gains"]["force"]["values"]["pi.ki_Nm_per_Ns"] == 1.5e-10
    assert {p.name for p in r.figures} == {"position_errors.png", "branch_forces.png", "branch_force_errors.png"}
    assert all(p.is_file() and p.parent == r.run_dir for p in r.figures)
    assert r.problems == [] and r.summary == json.loads((r.run_dir / "summary.json").read_text())
    # the same scenario as a file: the same run, number for number
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SHORT))
    f = pusupu.simulate(path, position_controller="three_loop", force_controller="pi", out=tmp_path / "from_file",
                        set=["dsp.pi.ki_Nm_per_Ns=1.5e-10"])
    assert f.summary["scenario"] == "short"
    assert f.summary["branch_force_error_N"] == r.summary["branch_force_error_N"]
    with np.load(r.run_dir / "signals.npz") as a, np.load(f.run_dir / "signals.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_default_out_is_a_new_folder_under_the_runs_root(tmp_path, monkeypatch):
    monkeypatch.setenv("PUSUPU_RUNS", str(tmp_path / "runs"))
    r = pusupu.simulate(SHORT)
    assert r.run_dir.parent == tmp_path / "runs" and r.run_dir.name.endswith("simulate-custom-imc-fofpid")
    assert (tmp_path / "runs" / "latest").resolve() == r.run_dir.resolve()


def test_a_shipped_name_and_a_path_resolve_as_the_command_line_does():
    with pusupu.scenario_path("dou_circle") as p:
        assert p == scenario_dir() / "dou_circle.yaml"
    with pytest.raises(InputError, match="dou_circle_noise"):        # the shipped names are listed
        with pusupu.scenario_path("no_such_scenario"):
            pass
    with pytest.raises(InputError, match="existing YAML file"):
        with pusupu.scenario_path("missing/file.yaml"):
            pass


@pytest.mark.parametrize("kwargs, words", [
    ({"scenario": dict(SHORT, no_such_key=1)}, ["scenario dict 'custom'", "no_such_key"]),
    ({"scenario": dict(SHORT, settle_s=-1.0)}, ["scenario dict 'custom'", "settle_s"]),
    ({"scenario": 42}, ["scenario", "dict of scenario keys"]),
    ({"scenario": SHORT, "name": "a/b"}, ["name", "letters, digits"]),
    ({"scenario": "dou_circle", "name": "x"}, ["only with a dict scenario"]),
    ({"scenario": SHORT, "force_controller": "pid"}, ["force_controller", "fofpid"]),
    ({"scenario": SHORT, "position_controller": "pid"}, ["position_controller", "three_loop"]),
    ({"scenario": SHORT, "set": {"dsp.pi.kp_Nm_per_N": "high"}}, ["pi.kp_Nm_per_N", "finite number"]),
    ({"scenario": SHORT, "set": {"plant.command_timeout_s": 3.0}}, ["gain of pmac or dsp"]),
    ({"scenario": SHORT, "set": "dsp.pi.kp_Nm_per_N=1"}, ["set", "NODE.PARAM=VALUE"]),
    ({"scenario": SHORT, "load_cell_noise_std_N": -2.0}, ["--load-cell-noise-std"]),
    ({"scenario": SHORT, "load_cell_noise_std_N": "loud"}, ["load_cell_noise_std_N", "loud"]),
    # ints beyond a float's range (float() raises OverflowError) are refused as numbers too
    ({"scenario": dict(SHORT, settle_s=10 ** 400)}, ["scenario dict 'custom'", "settle_s", "finite"]),
    ({"scenario": SHORT, "load_cell_noise_std_N": 10 ** 400}, ["load_cell_noise_std_N", "finite"]),
    ({"scenario": SHORT, "set": {"dsp.fofpid.k_p": 10 ** 400}}, ["fofpid.k_p", "finite number"]),
    ({"scenario": SHORT, "set": {"dsp.fofpid.band_rad_s": [1, 10 ** 400]}}, ["fofpid.band_rad_s"]),
])
def test_bad_input_raises_input_error_and_writes_nothing(tmp_path, kwargs, words):
    out = tmp_path / "never"
    with pytest.raises(InputError) as info:
        pusupu.simulate(out=out, **kwargs)
    for w in words:
        assert w in str(info.value)
    assert not out.exists()


def test_an_out_folder_that_is_not_empty_is_refused(tmp_path):
    (tmp_path / "kept.txt").write_text("mine")
    with pytest.raises(InputError, match="nothing is overwritten"):
        pusupu.simulate(SHORT, out=tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["kept.txt"]


def test_live_graph_checks_its_input_before_anything_starts(tmp_path):
    out = tmp_path / "never"
    with pytest.raises(InputError, match="no_such_key"):
        pusupu.LiveGraph(dict(SHORT, no_such_key=1), out=out)
    with pytest.raises(InputError, match="NODE.PARAM"):
        pusupu.LiveGraph(SHORT, set=["nosuchnode.x=1"], out=out)
    with pytest.raises(InputError, match="not through --set"):
        pusupu.LiveGraph(SHORT, set={"pmac.controller": "imc"}, out=out)
    graph = pusupu.LiveGraph(SHORT, out=out)          # valid: made, not started
    try:
        assert graph.proc is None and graph.end_time_s == pytest.approx(0.2)
        assert graph.check_sim_time(0.2) == 0.2
        with pytest.raises(InputError, match="sim_time_s"):
            graph.check_sim_time(0.25)                # beyond the run's last step
        with pytest.raises(RuntimeError, match="not started"):
            graph.get_parameter("plant", "load_cell_noise_std_N")
    finally:
        graph.close()
    assert not out.exists()


def test_set_entries():
    assert pusupu.set_entries(None) == []
    assert pusupu.set_entries({"dsp.fofpid.k_p": 2e-3, "pmac.x": [1.0, 2.5], "a.b": True}) == [
        "dsp.fofpid.k_p=0.002", "pmac.x=[1.0, 2.5]", "a.b=true"]
    for value in (1e-10, 1e20, -3.25e-7, 7, "text", [0.5, 1e-9]):      # YAML reads back the same value
        (entry,) = pusupu.set_entries({"n.p": value})
        assert yaml.safe_load(entry.partition("=")[2]) == value
    assert pusupu.set_entries(("dsp.a=1",)) == ["dsp.a=1"]
    with pytest.raises(InputError):
        pusupu.set_entries([1, 2])
    with pytest.raises(InputError):
        pusupu.set_entries({3: 1.0})


def test_load_run_arrays_are_the_run_folders_signals(dict_run):
    data = pusupu.load_run(dict_run.run_dir)
    assert data.summary == json.loads((dict_run.run_dir / "summary.json").read_text())
    with np.load(dict_run.run_dir / "signals.npz") as npz:
        saved = {k: npz[k] for k in npz.files}
    np.testing.assert_array_equal(data.t_s, saved["t_s"])
    assert data.t_s.shape == (STEPS,) and data.t_s[1] - data.t_s[0] == pytest.approx(1e-3)
    assert set(data) == set(saved) - {"t_s"} | {"position_error_m"}
    for k in set(saved) - {"t_s"}:
        np.testing.assert_array_equal(data[k], saved[k], err_msg=k)
        assert data.time(k) is data.t_s
    # the following error: reference minus encoder on axes 1-5 [m]
    np.testing.assert_array_equal(data["position_error_m"],
                                  saved["slider_reference_m"][:, :5] - saved["encoder_position_m"][:, :5])
    assert data.unit("branch_force_N") == "N" and data.unit("pose") == ("m", "m", "m", "rad", "rad", "rad")
    with pytest.raises(KeyError, match="branch_force_N"):
        data["no_such_signal"]
    with pytest.raises(InputError, match="run folder"):
        pusupu.load_run(dict_run.run_dir / "no_such_folder")


def test_dataframe_columns_units_and_values(dict_run):
    data = dict_run.load()
    frame = pusupu.to_dataframe(data)
    assert frame.index.name == "t_s"
    np.testing.assert_array_equal(frame.index.to_numpy(), data.t_s)
    units = frame.attrs["units"]
    assert list(units) == list(frame.columns)
    expected = []
    for name, values in data.items():
        assert name in pusupu.UNITS, f"{name} has no documented unit"
        if values.ndim == 1:
            expected.append(name)
            assert units[name] == pusupu.UNITS[name]
            np.testing.assert_array_equal(frame[name].to_numpy(), values)
            continue
        labels = pusupu.POSE_COMPONENTS if name == "pose" else [str(i) for i in range(1, values.shape[1] + 1)]
        for j, label in enumerate(labels):
            col = f"{name}[{label}]"
            expected.append(col)
            np.testing.assert_array_equal(frame[col].to_numpy(), values[:, j], err_msg=col)
    assert list(frame.columns) == expected
    assert {f"branch_force_N[{i}]" for i in range(1, 7)} <= set(frame.columns)
    assert {f"position_error_m[{i}]" for i in range(1, 6)} <= set(frame.columns)
    assert "position_error_m[6]" not in frame.columns
    assert units["branch_force_N[6]"] == "N" and units["speed_command_rad_s[1]"] == "rad/s"
    assert units["pose[x]"] == "m" and units["pose[gamma]"] == "rad" and units["load_cell_N"] == "N"
    # E of branch 6 from the frame is the summary's (Wen eq. 31)
    e6 = (frame["branch_force_N[6]"] - frame["branch_force_reference_N[6]"]).abs().mean()
    assert e6 == pytest.approx(dict_run.summary["branch_force_error_N"]["mean_abs"][5], rel=1e-12)
    # a path works as well as a RunData
    assert pusupu.to_dataframe(dict_run.run_dir).equals(frame)


def test_dataframe_of_a_result_a_path_or_loaded_signals(dict_run):
    """``to_dataframe`` takes what ``simulate`` returns, as well as a path, a RunData and
    signals already loaded (``run_signals.load_signals``); anything else: InputError."""
    from pusupu_analysis.run_signals import load_signals
    frame = pusupu.to_dataframe(dict_run.load())
    assert pusupu.to_dataframe(dict_run).equals(frame)
    assert pusupu.to_dataframe(str(dict_run.run_dir)).equals(frame)
    loaded = pusupu.to_dataframe(load_signals(dict_run.run_dir))
    assert loaded.equals(frame) and loaded.attrs["units"] == frame.attrs["units"]
    for bad in (42, {"branch_force_N": np.zeros((3, 6))}, {"t_s": np.zeros(3), "load_cell_N": np.zeros(4)}):
        with pytest.raises(InputError, match="run"):
            pusupu.to_dataframe(bad)


def test_load_run_of_a_graph_run_has_the_pose(tmp_path):
    """A graph run folder's bag records /pusupu/platform_pose every step: ``load_run``
    gives it as ``pose`` with the key and shape of a simulate run's (x, y, z [m], alpha,
    beta, gamma [rad]), equal to the engine's pose the bag was written from."""
    from pusupu_testing.inprocess_bag import run_folder_around, write_run_bag
    scenario = tmp_path / "short.yaml"
    scenario.write_text(yaml.safe_dump(SHORT, sort_keys=False))
    made = write_run_bag(scenario, tmp_path / "bag", "three_loop", "pi")
    rec = made["record"]
    from pusupu_analysis import results
    from pusupu_common.runs import write_summary
    run = run_folder_around(tmp_path / "bag", scenario, tmp_path / "run")
    ctx = results.context_from_run_folder(run)        # the summary pusupu run writes from its bag
    write_summary(run, results.summary_from_run_bag(results.read_run_bag(run / "bag", ctx), ctx))
    for source in (run, run / "bag", tmp_path / "bag"):        # a run folder, its bag, a bag alone
        data = pusupu.load_run(source)
        assert data["pose"].shape == rec.pose.shape == (STEPS, 6), source
        np.testing.assert_array_equal(data["pose"][:, :3], rec.pose[:, :3])
        # the orientation went through the message's quaternion: equal to rounding
        np.testing.assert_allclose(data["pose"][:, 3:], rec.pose[:, 3:], rtol=0, atol=1e-15)
        assert np.ptp(data["pose"][:, 0]) > 1e-3               # the platform moved 5 mm in x
        frame = pusupu.to_dataframe(data)
        assert [c for c in frame.columns if c.startswith("pose[")] == [f"pose[{c}]" for c in pusupu.POSE_COMPONENTS]


def test_markdown_table():
    import pandas as pd
    frame = pd.DataFrame({"n": [1, 22], "x [N]": [0.5, 1.0 / 3.0], "a|b": ["p|q", "r"]},
                         index=pd.Index(["run 1", "run 2"], name="run"))
    assert pusupu.markdown_table(frame, "{:.2f}").splitlines() == [
        "| run | n | x [N] | a\\|b |", "|---|---|---|---|", "| run 1 | 1 | 0.50 | p\\|q |", "| run 2 | 22 | 0.33 | r |"]
