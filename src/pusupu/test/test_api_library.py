"""The API is the library: every documented function of ``pusupu`` called as documented,
typed errors (InputError) on bad input with nothing written, nothing printed by the
library and nothing parsed from what a command prints, one driver of a graph run (the
child-process protocol of LiveGraph included), and the CLI a layer above the library.
(Graph runs themselves: test/test_api_graph.py.)"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import pusupu
from pusupu_common.validation import InputError

from pusupu_bringup import driver
from pusupu_bringup.driver import GraphOptions

from pusupu_testing.scenarios import SHORT, SHORT_STEPS, write_scenario

SRC = Path(__file__).resolve().parents[2]          # src/


def test_import_pusupu_is_the_api_loaded_on_first_use():
    """``import pusupu`` is light, and so are its submodules (the command imports them):
    pusupu.api is loaded on the first use of one of its names, which are then pusupu's."""
    code = ("import sys, pusupu, pusupu.cli, pusupu.commands; "
            "light = 'pusupu.api' not in sys.modules; f = pusupu.simulate; "
            "import pusupu.api as api; print(light, f is api.simulate, sorted(set(api.__all__) - set(dir(pusupu))))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["True", "True", "[]"]
    with pytest.raises(AttributeError, match="no_such_name"):
        pusupu.no_such_name


def test_every_public_function_is_documented_with_its_parameters():
    import inspect
    for name in pusupu.api.__all__:
        obj = getattr(pusupu, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        doc = inspect.getdoc(obj) or ""
        assert len(doc) > 40, name
        if inspect.isfunction(obj):
            for param in inspect.signature(obj).parameters:
                if param not in ("more", "values", "value"):
                    assert param in doc or "those of :func:" in doc or "arguments" in doc.lower(), (name, param)


def test_the_library_prints_nothing(tmp_path, capsys):
    """simulate, analyze, report, dou_example: results returned, not printed (a command's
    printing can change without the API noticing)."""
    r = pusupu.simulate(SHORT, out=tmp_path / "sim", name="short")
    a = pusupu.analyze(r.run_dir, out=tmp_path / "an", figures=False)
    html = pusupu.report(r.run_dir, out=tmp_path / "r.html", max_points=50)
    dou = pusupu.dou_example(out=tmp_path / "dou", dt_s=0.01)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    assert r.ok and r.summary == json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert a.exit_code == 0 and a.folder == tmp_path / "an" and a.source == "signals.npz"
    assert a.summaries[0]["scenario"] == "short" and a.steps == len(r.load().t_s)
    assert html == tmp_path / "r.html" and html.stat().st_size > 0
    assert Path(dou["run_dir"]) == tmp_path / "dou" and set(dou["peak_branch_force_N"]) == {
        "non_redundant", "wls", "minimax"}


def test_the_api_does_not_change_with_the_commands_printing(tmp_path, monkeypatch, capsys):
    """The verbs print; the API returns the same thing whatever they print."""
    from pusupu import cli
    from pusupu.verbs import simulate as verb
    monkeypatch.setattr(verb, "print_robot_table", lambda summary: print("a changed table"))
    assert cli.main(["simulate", "--scenario", str(_scenario_file(tmp_path)), "--out", str(tmp_path / "cli")]) == 0
    assert capsys.readouterr().out == f"a changed table\nrun folder: {tmp_path / 'cli'}\n"
    r = pusupu.simulate(_scenario_file(tmp_path), out=tmp_path / "api")
    assert r.ok and r.run_dir == tmp_path / "api" and r.summary["branch_force_error_N"] == json.loads(
        (tmp_path / "cli" / "summary.json").read_text())["branch_force_error_N"]


def _scenario_file(tmp_path: Path) -> Path:
    return write_scenario(tmp_path, "short", SHORT)


def _sources(*parts: str) -> dict[Path, str]:
    files = []
    for part in parts:
        p = SRC / part
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    return {f: f.read_text(encoding="utf-8") for f in files}


def test_nothing_reads_what_a_command_prints():
    """No API, verb or driver module captures stdout or looks for a printed line."""
    for path, text in _sources("pusupu/pusupu", "pusupu_bringup/pusupu_bringup/driver.py",
                               "pusupu_bringup/pusupu_bringup/live_graph.py").items():
        for bad in ("redirect_stdout", "redirect_stderr", "capture_output", "stdout=subprocess.PIPE",
                    "startswith(\"run folder", "RUN_FOLDER_LINE", "[\"pusupu\", \"run\"", "\"run\", \"--no-progress\""):
            assert bad not in text, (path.name, bad)


def test_one_driver_of_a_graph_run():
    """GraphRun is made by the driver alone (pusupu run, run_graph, LiveGraph and compare
    --engine graph all go through driver.plan / driver.drive)."""
    makers = [path.relative_to(SRC) for path, text in _sources(
        *(p.name + "/" + p.name for p in SRC.glob("pusupu*") if (p / p.name).is_dir() and p.name != "pusupu_testing")
    ).items()
        if "GraphRun(" in text and "class GraphRun" not in text]      # (test support aside)
    assert makers == [Path("pusupu_bringup/pusupu_bringup/driver.py")]
    for verb in ("pusupu/pusupu/verbs/run.py", "pusupu_experiments/pusupu_experiments/compare.py",
                 "pusupu_bringup/pusupu_bringup/live_graph.py"):
        assert "driver" in (SRC / verb).read_text(), verb


def test_the_library_packages_do_not_import_the_cli():
    """The layering: nothing below the pusupu package imports it."""
    for path, text in _sources(*(p.name + "/" + p.name for p in SRC.glob("pusupu_*")
                                 if (p / p.name).is_dir())).items():
        for node in ast.walk(ast.parse(text)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert name != "pusupu" and not name.startswith("pusupu."), (str(path.relative_to(SRC)), name)


def test_every_command_is_a_verb_module_with_register_and_main():
    from pusupu.commands import SUBCOMMANDS
    import importlib
    for name, module in SUBCOMMANDS.items():
        assert module == f"pusupu.verbs.{name}"
        m = importlib.import_module(module)
        assert callable(m.register) and callable(m.main)
    for lib in ("pusupu_sim.simulate", "pusupu_sim.dou_example", "pusupu_analysis.analyze", "pusupu_analysis.report",
                "pusupu_bag.repair", "pusupu_bag_transport.player", "pusupu_bringup.orchestrator",
                "pusupu_experiments.compare", "pusupu_experiments.sensitivity"):
        m = importlib.import_module(lib)
        assert not hasattr(m, "register") and not hasattr(m, "main") and not hasattr(m, "_main"), lib


@pytest.mark.parametrize("path, limit", [("pusupu/pusupu/api.py", 600),
                                         ("pusupu_experiments/pusupu_experiments/sensitivity.py", 600),
                                         ("pusupu_experiments/pusupu_experiments/compare.py", 600)])
def test_modules_stay_below_their_size(path, limit):
    assert len((SRC / path).read_text().splitlines()) < limit


@pytest.mark.parametrize("call, words", [
    (lambda o: pusupu.analyze(o / "no_such_run", out=o / "out"), ["no_such_run"]),
    (lambda o: pusupu.analyze([], out=o / "out"), ["paths"]),
    (lambda o: pusupu.report(o / "no_such_run", out=o / "out.html"), ["run folder", "no_such_run"]),
    (lambda o: pusupu.replay(o / "no_such_bag"), ["bag", "no_such_bag"]),
    (lambda o: pusupu.replay(o / "no_such_bag", rate=-1.0), ["--rate"]),
    (lambda o: pusupu.replay(o / "no_such_bag", node_name="a b"), ["node"]),
    (lambda o: pusupu.compare(noise_std_N=0.0, out=o / "out"), ["--noise-std"]),
    (lambda o: pusupu.compare(engine="ros", out=o / "out"), ["--engine"]),
    (lambda o: pusupu.compare(engine="graph", seeds=3, out=o / "out"), ["--seeds"]),
    (lambda o: pusupu.sensitivity(seeds=1, out=o / "out"), ["--seeds"]),
    (lambda o: pusupu.sensitivity(friction_scales=[-1.0], quick=True, out=o / "out"), ["--friction-scales"]),
    (lambda o: pusupu.sensitivity(delays=[1, 1], quick=True, out=o / "out"), ["--delays", "each value once"]),
    (lambda o: pusupu.dou_example(out=o / "out", geometry=o / "none.yaml"), ["none.yaml"]),
    (lambda o: pusupu.repair_bag(o / "no_such_bag", out=o / "out"), ["no_such_bag"]),
    (lambda o: pusupu.run_graph(SHORT, force_controller="pid", out=o / "out"), ["force_controller", "fofpid"]),
    (lambda o: pusupu.run_graph(SHORT, rate=5000.0, out=o / "out"), ["--rate"]),
    (lambda o: pusupu.run_graph(SHORT, realtime=True, rate=1.0, out=o / "out"), ["--rate", "--realtime"]),
    (lambda o: pusupu.run_graph("wen_axis_load_step", out=o / "out"), ["robot scenario"]),
    (lambda o: pusupu.LiveGraph(SHORT, load_cell_noise_std_N=-1.0, out=o / "out"), ["--load-cell-noise-std"]),
])
def test_bad_input_raises_input_error_before_anything_is_written(tmp_path, call, words):
    with pytest.raises(InputError) as info:
        call(tmp_path)
    for w in words:
        assert w in str(info.value), str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_graph_options_round_trip_and_refuse_unknown_keys():
    options = GraphOptions(scenario="dou_circle", set=("dsp.pi.kp_Nm_per_N=0.01",), rate=2.0, duration_s=0.1)
    assert GraphOptions.from_json(options.to_json()) == options
    with pytest.raises(InputError, match="no_such_option"):
        GraphOptions.from_json(json.dumps({"scenario": "dou_circle", "no_such_option": 1}))


def test_the_driver_child_reports_bad_input_in_its_error_file(tmp_path):
    """``python -m pusupu_bringup.driver OPTIONS ERROR``: bad input is exit code 2 and the
    error, as data, in ERROR (the parent raises it again); nothing started or written."""
    options = tmp_path / "options.json"
    options.write_text(GraphOptions(scenario="no_such_scenario", out=str(tmp_path / "run")).to_json())
    error = tmp_path / "error.json"
    r = subprocess.run([sys.executable, "-m", "pusupu_bringup.driver", str(options), str(error)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    data = json.loads(error.read_text())
    assert data["kind"] == "input" and "no_such_scenario" in data["message"] and "dou_circle" in data["allowed"]
    assert not (tmp_path / "run").exists()


def test_plan_checks_everything_pusupu_run_checks(tmp_path):
    run = driver.plan(GraphOptions(scenario=str(_scenario_file(tmp_path)), position_controller="three_loop",
                                   force_controller="pi", rate=2.0, progress=False))
    assert run.n_steps == SHORT_STEPS and run.cfg["lockstep_rate"] == 2.0 and run.run_dir is None
    with pytest.raises(InputError, match="NODE.PARAM"):
        driver.plan(GraphOptions(scenario=str(_scenario_file(tmp_path)), set=("nosuchnode.x=1",), progress=False))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.yaml"]
