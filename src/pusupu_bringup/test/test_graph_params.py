"""What pusupu run hands its nodes (graph_params): every --set and option checked
against the nodes' schemas before anything starts, the configuration copies the nodes
read, the run-time parameter changes for the summary, the parameters graph_startup builds
and a run cut at duration_s. No ROS, no processes."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from pusupu_bringup import graph_params as gp

from pusupu_analysis import run_params as rp
from pusupu_bringup import graph_startup as gs
from pusupu.cli import main
from pusupu_sim.engine import steps_until
from pusupu_bringup.orchestrator import GraphRun
from pusupu_scenarios.scenario import load_robot_scenario
from pusupu_common.validation import InputError
from pusupu_testing.scenarios import TINY, TINY_STEPS
from pusupu_testing.scenarios import write_scenario as scenario


@pytest.mark.parametrize("entry, words", [
    ("pmac.nonexistent=1", ["'nonexistent'", "node pmac", "inject_nan_at_step, inject_stall_at_step, state_every_n_steps"]),
    ("pmac.controller=pid", ["'controller'", "node pmac", "'pid'", "--position-controller"]),
    ("pmac.state_every_n_steps=0", ["'state_every_n_steps'", "node pmac", "= 0", "1 .. 1000000"]),
    ("planner.lookahead_steps=100000", ["'lookahead_steps'", "node planner", "100000", "1 .. 4990"]),
    ("pmac.state_every_n_steps=[1,", ["'state_every_n_steps'", "node pmac", "'[1,'", "YAML"]),
    ("plant.scenario_file=x.yaml", ["'scenario_file'", "node plant", "pusupu run"]),
    ("plant.load_cell_noise_std_N=3", ["--load-cell-noise-std"]),
    ("recorder.compression=brotli", ["'compression'", "node recorder", "'zstd', 'lz4', 'none'"]),
    ("nosuchnode.x=1", ["NODE.PARAM=VALUE", "recorder, planner, pmac, dsp, plant"]),
])
def test_set_refused_naming_node_parameter_value_and_allowed(entry, words):
    with pytest.raises(InputError) as info:
        gp.parse_sets([entry])
    text = str(info.value)
    for w in words:
        assert w in text, (w, text)


def test_set_values_typed_by_schema():
    assert gp.parse_sets(["plant.branch_force_limit_N=200", "planner.lookahead_steps=499",
                          "plant.status_period_s=1e-1"]) == {
        "plant": {"branch_force_limit_N": 200.0, "status_period_s": 0.1}, "planner": {"lookahead_steps": 499}}


def test_run_set_and_settable_partition_the_declared_parameters():
    for node, schema in rp.SCHEMAS.items():
        run_set = {p for n, p in gp.RUN_SET if n == node}
        assert run_set <= set(schema.names()), node
        assert set(gp.settable()[node]) == set(schema.names()) - run_set
    for (node, name) in gp.RUN_SET:
        with pytest.raises(InputError, match="not through --set"):
            gp.parse_sets([f"{node}.{name}={rp.SCHEMAS[node].default(name)!r}"])


@pytest.mark.parametrize("argv, words", [
    (["--set", "pmac.state_every_n_steps=0"], ["state_every_n_steps", "1 .. 1000000"]),
    (["--set", "pmac.x=[1,"], ["'x'", "node pmac"]),
    (["--load-cell-noise-std", "inf"], ["--load-cell-noise-std", "inf", "finite"]),
    (["--load-cell-noise-std", "1e30"], ["--load-cell-noise-std", "1e+30", "1000.0"]),
    (["--command-timeout", "0"], ["--command-timeout", "command_timeout_s", "600.0"]),
])
def test_bad_parameters_exit_2_before_anything_starts(tmp_path, capsys, argv, words):
    out = tmp_path / "never"
    assert main(["run", "--scenario", str(scenario(tmp_path)), "--no-progress", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, (w, err)
    assert "Traceback" not in err and not out.exists()


def test_graph_run_params_are_the_schemas(tmp_path):
    run = GraphRun(str(scenario(tmp_path)), "three_loop", "pi", 2.0, overrides={"planner": {"lookahead_steps": 7}})
    p = run.params()
    assert set(p) == set(rp.SCHEMAS)
    for node, values in p.items():
        assert set(values) <= set(rp.SCHEMAS[node].names()), node
    assert p["pmac"]["controller"] == "three_loop" and p["plant"]["load_cell_noise_std_N"] == 2.0
    assert p["planner"]["lookahead_steps"] == 7
    with pytest.raises(InputError, match="lookahead_steps"):
        GraphRun(str(scenario(tmp_path)), overrides={"planner": {"lookahead_steps": 5000}})


def test_snapshot_copies_what_was_validated(tmp_path):
    geom = gp.read_yaml(gp.package_configs()[("pusupu_dynamics", "geometry_default.yaml")])
    (tmp_path / "geoms").mkdir()
    (tmp_path / "geoms" / "g.yaml").write_text(yaml.safe_dump(geom))
    path = scenario(tmp_path, geometry="geoms/g.yaml")
    snap = gp.ConfigSnapshot(path)
    snap.verify()
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    out = snap.write(run_dir)
    copied = gp.read_yaml(out / gp.SCENARIO_COPY)
    assert copied == dict(TINY, geometry=gp.GEOMETRY_COPY)
    assert gp.read_yaml(out / gp.GEOMETRY_COPY) == geom
    for (pkg, name), src in gp.package_configs().items():
        assert (out / pkg / name).read_bytes() == src.read_bytes()
    # changed after the snapshot (while validating): refused, naming the file
    path.write_text(yaml.safe_dump(dict(TINY, geometry="geoms/g.yaml", settle_s=0.5)))
    with pytest.raises(InputError, match="tiny.yaml"):
        snap.verify()
    snap = gp.ConfigSnapshot(path)
    snap.verify()
    (tmp_path / "geoms" / "g.yaml").write_text(yaml.safe_dump(dict(geom, home_height_m=0.41)))
    with pytest.raises(InputError, match="g.yaml"):
        snap.verify()


def _event(node, sec, nsec, **values):
    types = {float: (3, "double_value"), bool: (1, "bool_value"), int: (2, "integer_value")}
    params = []
    for name, v in values.items():
        code, field = types[type(v)]
        params.append(SimpleNamespace(name=name, value=SimpleNamespace(type=code, **{field: v})))
    return SimpleNamespace(node=node, stamp=SimpleNamespace(sec=sec, nanosec=nsec), changed_parameters=params)


def test_parameter_changes_chain_from_the_start_values():
    start = {"plant": {"load_cell_noise_std_N": -1.0, "command_timeout_s": 5.0}, "planner": {"lookahead_steps": 50}}
    events = [(0, _event("/plant", 0, 120_000_000, load_cell_noise_std_N=3.0)),
              (1, _event("/other", 0, 130_000_000, x=1.0)),               # not a graph node
              (2, _event("/plant", 1, 500_000_000, load_cell_noise_std_N=0.0, use_sim_time=True)),
              (3, _event("/planner", 2, 0, lookahead_steps=20))]
    changes = rp.parameter_changes(events, start)
    assert changes == [
        {"node": "plant", "parameter": "load_cell_noise_std_N", "from": -1.0, "to": 3.0, "sim_time_s": 0.12,
         "took_effect": None},
        {"node": "plant", "parameter": "load_cell_noise_std_N", "from": 3.0, "to": 0.0, "sim_time_s": 1.5,
         "took_effect": None},
        {"node": "planner", "parameter": "lookahead_steps", "from": 50, "to": 20, "sim_time_s": 2.0,
         "took_effect": None}]
    assert math.isclose(changes[0]["sim_time_s"], 0.12)


def test_a_change_stamped_at_or_after_the_last_step_took_no_effect():
    """A node stamps a change with the step it handled last and uses it from the next one:
    stamped at the run's last step (or later), no step used it."""
    start = {"plant": {"load_cell_noise_std_N": 0.0}}
    last_ns = 1_500_000_000
    events = [(0, _event("/plant", 1, 499_000_000, load_cell_noise_std_N=1.0)),     # one step before the last
              (1, _event("/plant", 1, 500_000_000, load_cell_noise_std_N=2.0)),     # at the last step
              (2, _event("/plant", 1, 600_000_000, load_cell_noise_std_N=3.0))]     # after it (deactivating)
    changes = rp.parameter_changes(events, start, last_step_ns=last_ns)
    assert [c["took_effect"] for c in changes] == [True, False, False]
    from pusupu_analysis.results import parameter_change_flags
    flags = parameter_change_flags(changes)
    assert flags["parameters_changed_during_run"] is True
    assert [c["to"] for c in flags["parameter_changes_without_effect"]] == [2.0, 3.0]
    assert parameter_change_flags([]) == {"parameters_changed_during_run": False,
                                          "parameter_changes_without_effect": []}


def test_node_params_paths_realtime_and_overrides(tmp_path):
    sc = load_robot_scenario(str(scenario(tmp_path)))
    cfg = gs.graph_defaults()
    args = dict(position_controller="imc", force_controller="pi", n_steps=51, noise_std_N=None, realtime=False,
                overrides={})
    before = gs.node_params(sc, cfg, None, **args)
    assert before["plant"]["scenario_file"] == "" and before["recorder"]["bag_path"] == ""
    assert before["plant"]["n_steps"] == 51 and before["plant"]["load_cell_noise_std_N"] == -1.0
    # lockstep: the critical chain at normal scheduling (graph.yaml lockstep_chain_priority:
    # under SCHED_FIFO it starved every other program, the ros2 tools included); the
    # planner and the recorder have no priority parameter
    assert cfg["chain_priority"] is None and cfg["lockstep_chain_priority"] == 0
    assert all(before[n]["realtime_priority"] == 0 for n in gp.CHAIN_NODES)
    assert not any("realtime_priority" in before[n] for n in ("planner", "recorder"))
    fifo = gs.node_params(sc, dict(cfg, chain_priority=50), None, **args)      # --chain-priority 50
    assert all(fifo[n]["realtime_priority"] == 50 for n in gp.CHAIN_NODES)
    # real time: SCHED_FIFO by default (graph.yaml realtime_chain_priority)
    assert cfg["realtime_chain_priority"] == 50
    rt_default = gs.node_params(sc, cfg, None, **dict(args, realtime=True))
    assert all(rt_default[n]["realtime_priority"] == 50 for n in gp.CHAIN_NODES)
    with pytest.raises(InputError, match=r"--chain-priority.*99"):
        gs.node_params(sc, dict(cfg, chain_priority=100), None, **args)
    with pytest.raises(InputError, match="set by --chain-priority"):
        gp.parse_sets(["pmac.realtime_priority=10"])
    run_dir = tmp_path / "run"
    after = gs.node_params(sc, cfg, run_dir, **args)
    assert after["recorder"]["bag_path"] == str(run_dir / "bag") and after["pmac"]["config_dir"] == str(run_dir / "config")
    rt = gs.node_params(sc, dict(cfg, lookahead_steps=10, chain_priority=40), None, **dict(args, realtime=True))
    assert rt["planner"]["lookahead_steps"] == 500                  # half a second at 1 kHz
    assert all(rt[n]["realtime_priority"] == 40 for n in ("plant", "pmac", "dsp"))
    with pytest.raises(InputError, match="--set planner.lookahead_steps"):
        gs.node_params(sc, cfg, None, **dict(args, overrides={"planner": {"lookahead_steps": 10 ** 6}}))


def test_stall_window_covers_several_plant_status_periods(tmp_path):
    # the plant's step reaches the orchestrator in its periodic statuses
    assert GraphRun(str(scenario(tmp_path)), progress=False).stall_s() == 10.0          # 5 s + 5 s
    slow = GraphRun(str(scenario(tmp_path)), progress=False, overrides={"plant": {"status_period_s": 30.0}})
    assert slow.stall_s() == 120.0


def test_graph_run_cut_at_duration_s(tmp_path):
    path = str(scenario(tmp_path))
    whole = GraphRun(path, progress=False)
    cut = GraphRun(path, progress=False, duration_s=0.02)
    assert whole.n_steps == whole.table.n_steps == TINY_STEPS
    assert cut.n_steps == steps_until(cut.scenario, cut.table, 0.02, "x") == 21       # t = 0 .. 0.020 s
    assert np.isclose(cut.table.t_s[cut.n_steps - 1], 0.02)
    assert cut.params()["plant"]["n_steps"] == 21
    with pytest.raises(InputError, match=r"GraphRun: duration_s = 5.0 .* in \(0, 0.3\] s"):
        GraphRun(path, progress=False, duration_s=5.0)


@pytest.fixture(scope="module")
def run_params(tmp_path_factory) -> tuple[str, dict]:
    """A run's params.yaml as written (its text) and the parameters it was written from:
    one GraphRun (it plans the scenario) for every case below."""
    from pusupu_ros.node_base import write_params_file
    d = tmp_path_factory.mktemp("params")
    params = GraphRun(str(scenario(d)), "imc", "fofpid").params()
    return write_params_file(d / "params.yaml", params).read_text(), params


@pytest.mark.parametrize("change, words", [
    (lambda t: t + "stranger:\n  ros__parameters:\n    x: 1\n", ["node = 'stranger'", "recorder, planner"]),
    (lambda t: t.replace("realtime: false", "realtime: 'false'"), ["'realtime' of node plant", "'false'",
                                                                   "true or false"]),
    (lambda t: t.replace("load_cell_noise_std_N: -1.0", "load_cell_noise_std_N: lots"),
     ["'load_cell_noise_std_N' of node plant", "'lots'", "[-1.0, 1000.0]"]),
    (lambda t: t.replace("fofpid.k_p: ", "fofpid.k_p: .nan #"), ["'fofpid.k_p' of node dsp", "nan", "finite"]),
    (lambda t: t.replace("imc.lambda1_s: ", "imc.lambda1_s: [1, 2] #"), ["'imc.lambda1_s' of node pmac", "[1, 2]"]),
    (lambda t: t.replace("pmac:\n  ros__parameters:", "pmac:\n  ros_parameters:"),
     ["section of node pmac", "ros__parameters"]),
    (lambda t: t + "dsp2: " + "[" * 50000 + "]" * 50000 + "\n", ["nesting depth"]),
    (lambda t: "- 1\n- 2\n", ["top level", "mapping"]),
])
def test_run_params_read_back_checked_by_the_schemas(tmp_path, run_params, change, words):
    """``pusupu analyze`` reads a run folder's params.yaml: every node known, every value
    of its schema's type and range, or an InputError naming the file, node and value."""
    text, params = run_params
    path = tmp_path / "params.yaml"
    path.write_text(text)
    assert rp.read_run_params(path) == params
    path.write_text(change(path.read_text()))
    with pytest.raises(InputError) as info:
        rp.read_run_params(path)
    for w in [str(path), *words]:
        assert w in str(info.value), (w, str(info.value))


# --------------------------------------------------------------------------- who sets what

def test_run_params_is_the_one_table_of_what_a_run_sets(tmp_path, monkeypatch):
    sc = load_robot_scenario(scenario(tmp_path))
    p = gs.node_params(sc, gs.graph_defaults(), None, "imc", "pi", 10, None, False, {})
    gains = {(n, g) for n, m in rp.GAIN_MODULES.items() for g in m.GAIN_NAMES}      # added: the gains that ran
    assert {(n, k) for n, v in p.items() for k in v} - gains == \
        {(n, k) for n, ps in gp.RUN_PARAMS.items() for k in ps}
    constants = {("plant", k): gp.MODEL_CONSTANT for k in rp.SCHEMAS["plant"].names() if k.startswith(("model.", "drive."))}
    assert len(constants) > 30
    assert gp.RUN_SET == {**{(n, k): r.by for n, ps in gp.RUN_PARAMS.items() for k, r in ps.items() if not r.settable},
                          **constants}
    assert gs.NODE_DEFAULTS == {"lookahead_steps": ("planner", "lookahead_steps"),
                                "state_every_n_steps": ("pmac", "state_every_n_steps"),
                                "command_timeout_s": ("plant", "command_timeout_s"),
                                "lockstep_rate": ("plant", "lockstep_rate")}
    # a parameter the table leaves out (or names without node_params setting it) is refused
    table = {n: dict(v) for n, v in gp.RUN_PARAMS.items()}
    del table["plant"]["n_steps"]
    monkeypatch.setattr(gp, "RUN_PARAMS", table)
    with pytest.raises(RuntimeError, match="n_steps"):
        gs.node_params(sc, gs.graph_defaults(), None, "imc", "pi", 10, None, False, {})


def test_a_settable_run_parameter_takes_set_and_a_fixed_one_names_what_sets_it():
    assert gp.RUN_PARAMS["planner"]["lookahead_steps"].settable
    assert gp.parse_sets(["planner.lookahead_steps=7"]) == {"planner": {"lookahead_steps": 7}}
    with pytest.raises(InputError) as info:
        gp.parse_sets(["plant.n_steps=7"])
    assert gp.RUN_PARAMS["plant"]["n_steps"].by in str(info.value) and "--set takes" in str(info.value)


def test_the_plants_physical_constants_are_parameters_set_by_no_run():
    from pusupu_plant_sim.plant import default_plant_config
    schema = rp.SCHEMAS["plant"]
    assert schema.default("model.compliance.stiffness_N_m") == 2.0e7 and schema["model.compliance.stiffness_N_m"].read_only
    assert default_plant_config().compliance.stiffness_N_m == schema.default("model.compliance.stiffness_N_m")
    assert default_plant_config().friction.rail_coulomb_N == (schema.default("model.friction.rail.coulomb_N"),) * 6
    with pytest.raises(InputError) as info:
        gp.parse_sets(["plant.model.compliance.stiffness_N_m=1e7"])
    assert "physical constant" in str(info.value) and "--set takes" in str(info.value)


def test_graph_settings_are_the_graph_schema():
    schema = gp.graph_schema()
    cfg = gs.graph_defaults()
    assert {k: cfg[k] for k in schema.names()} == {n: schema.default(n) for n in schema.names()}
    assert set(cfg) == set(schema.names()) | set(gs.NODE_DEFAULTS) | {"chain_priority"}
    assert cfg["command_timeout_s"] == rp.SCHEMAS["plant"].default("command_timeout_s")


def test_markdown_reference_has_every_node_parameter_and_who_sets_it():
    text = gp.markdown_reference()
    for node, schema in [*rp.SCHEMAS.items(), ("graph", gp.graph_schema())]:
        assert f"### {node}\n" in text
        for name in schema.names():
            assert f"| `{name}` |" in text, (node, name)

    def row(node, name):
        section = text.split(f"### {node}\n", 1)[1].split("\n### ", 1)[0]
        return next(line for line in section.splitlines() if line.startswith(f"| `{name}` |"))
    assert gp.RUN_PARAMS["planner"]["duration_s"].by in row("planner", "duration_s")
    assert "`--set`" in row("dsp", "fofpid.k_p") and "--chain-priority" in row("plant", "realtime_priority")
    assert "physical constant" in row("plant", "drive.screw_lead_m")
    assert "(&lt;dir&gt;/&lt;package&gt;/&lt;file&gt;)" in row("planner", "config_dir")      # text, not HTML
    assert "| 0.005 " not in row("pmac", "following_error.warning_m") and "`0.005`" in row("pmac", "following_error.warning_m")


# --------------------------------------------------------------------------- following-error limits

def test_following_error_limits_are_pmac_parameters_checked_before_a_run():
    assert rp.SCHEMAS["pmac"].default("following_error.warning_m") == 0.005
    assert rp.SCHEMAS["pmac"].default("following_error.fatal_m") == 0.020
    assert gp.parse_sets(["pmac.following_error.fatal_m=0.05"]) == {"pmac": {"following_error.fatal_m": 0.05}}
    with pytest.raises(InputError) as info:          # a warning beyond the fatal limit: refused, naming the --set
        gp.check_node_params({"pmac": {"following_error.warning_m": 0.03}},
                             {("pmac", "following_error.warning_m"): "--set pmac.following_error.warning_m=0.03"})
    assert "fatal_m" in str(info.value) and "--set pmac.following_error.warning_m=0.03" in str(info.value)
    # the in-process engine takes the same values as the node (compare-inprocess)
    assert rp.controller_params({"pmac": {"following_error.fatal_m": 0.05}})["pmac"]["following_error.fatal_m"] == 0.05


def test_the_engine_builds_the_limits_it_is_given(tmp_path):
    from pusupu_sim.engine import build_components
    sc = load_robot_scenario(scenario(tmp_path))
    _, pmac, _, _ = build_components(sc, "imc", "pi", controller_params={"pmac": {"following_error.fatal_m": 0.05}})
    assert (pmac.monitor.limits.warning_m, pmac.monitor.limits.fatal_m) == (0.005, 0.05)
    _, pmac, _, _ = build_components(sc, "imc", "pi")
    assert (pmac.monitor.limits.warning_m, pmac.monitor.limits.fatal_m) == (0.005, 0.020)
