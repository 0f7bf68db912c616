"""``pusupu sensitivity``: the plant grid, the statistics, the heat maps and the paragraph
written from the numbers; the command run as a user runs it."""

from __future__ import annotations

import json
import re
import subprocess

import numpy as np
import pytest
import scipy.stats

from pusupu import cli
from pusupu_experiments import cluster

from pusupu_experiments import compare

from pusupu_experiments import sensitivity
from pusupu_common.validation import InputError
from pusupu_testing.refusals import assert_process_refused, nothing_written, refused
from pusupu_testing.commands import PUSUPU



# -- the paired comparison (analysis's interval and test, as the study combines them) --------
@pytest.mark.parametrize("shift", [0.0, 0.3, -2.0])
def test_paired_difference_is_scipys_paired_t_test(shift):
    rng = np.random.default_rng(7)
    base = rng.normal(10.0, 3.0, 6)
    new = base + shift + rng.normal(0.0, 0.5, 6)    # paired: the common part cancels
    got = sensitivity.paired_difference(new, base)
    ref = scipy.stats.ttest_rel(new, base)
    d = new - base
    low, high = scipy.stats.t.interval(0.95, 5, loc=d.mean(), scale=scipy.stats.sem(d))
    assert got["mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert got["ci_low"] == pytest.approx(low, rel=1e-10) and got["ci_high"] == pytest.approx(high, rel=1e-10)
    assert got["t"] == pytest.approx(ref.statistic, rel=1e-10) and got["p"] == pytest.approx(ref.pvalue, rel=1e-10)
    # the 95 % CI excludes 0 exactly when the two-sided p is below 5 %
    assert got["significant"] == (ref.pvalue < 0.05) == (got["ci_low"] > 0 or got["ci_high"] < 0)


def test_paired_difference_with_zero_spread_and_bad_samples():
    got = sensitivity.paired_difference([2.0, 3.0], [1.0, 2.0])
    assert got["ci_low"] == got["ci_high"] == 1.0 and got["significant"]
    with pytest.raises(InputError):
        sensitivity.paired_difference([1.0, 2.0, 3.0], [1.0, 2.0])
    with pytest.raises(InputError):
        sensitivity.paired_difference([1.0, float("nan")], [1.0, 2.0])


# -- the grid -------------------------------------------------------------------------------
def test_grid_scenario_sets_the_three_phenomena_and_the_seed():
    shipped = sensitivity.grid_scenario((1.0, 1, 200.0), 1)
    doubled = sensitivity.grid_scenario((2.0, 3, 50.0), 4)
    off = sensitivity.grid_scenario((0.0, 0, 0.0), 2)
    f1, f2 = shipped.plant_config.friction, doubled.plant_config.friction
    assert f1.enabled and f2.enabled and not off.plant_config.friction.enabled
    for name in ("rail_coulomb_N", "rail_breakaway_N", "rail_viscous_N_s_m", "screw_coulomb_Nm",
                 "screw_breakaway_Nm", "screw_viscous_Nm_s_rad"):
        assert np.allclose(np.array(getattr(f2, name)), 2.0 * np.array(getattr(f1, name)))
        assert max(getattr(f1, name)) > 0
    assert f2.stribeck_velocity_m_s == f1.stribeck_velocity_m_s
    assert (shipped.link.delay_periods, doubled.link.delay_periods, off.link.delay_periods) == (1, 3, 0)
    cells = [s.plant_config.load_cell for s in (shipped, doubled, off)]
    assert [c.bandwidth_hz for c in cells] == [200.0, 50.0, 0.0]
    assert [c.seed for c in cells] == [1, 4, 2]
    # friction x1, delay 1, 200 Hz is the shipped plant
    from pusupu_scenarios.scenario import load_robot_scenario
    ref = load_robot_scenario("dou_circle")
    assert shipped.plant_config == ref.plant_config and shipped.link == ref.link


def test_shipped_point_seed_1_is_the_compare_run():
    """Friction x1, delay 1, 200 Hz on seed 1 is pusupu compare's noisy run, number for number."""
    from pusupu_sim.engine import run_in_process
    from pusupu_scenarios.scenario import load_robot_scenario
    ref = run_in_process(load_robot_scenario(compare.SCENARIO), "imc", "fofpid",
                         load_cell_noise_std_N=compare.DEFAULT_NOISE_STD_N, duration_s=compare.QUICK_DURATION_S)
    got = sensitivity.run_job(sensitivity.RunSpec((1.0, 1, 200.0), 1, "imc", "fofpid", compare.QUICK_DURATION_S))
    assert got["fault"] is None and got["E_N"] == compare.cell_numbers(ref)["E_N"]
    other = sensitivity.run_job(sensitivity.RunSpec((1.0, 1, 200.0), 2, "imc", "fofpid", compare.QUICK_DURATION_S))
    assert other["E_N"] != got["E_N"]        # another seed, another noise sequence


@pytest.mark.parametrize("controller", sensitivity.FORCE_CONTROLLERS)
def test_unit_from_gains_inverts_the_tunings_map(controller):
    from pusupu_experiments import tuning
    from pusupu_force_ctrl.factory import controller_parameters
    for u in np.random.default_rng(5).uniform(0, 1, (20, len(tuning.PARAMETERS[controller]))):
        assert np.allclose(tuning.unit_from_gains(controller, tuning.gains_from_unit(controller, u)), u,
                           atol=1e-12)
    shipped = controller_parameters(controller)
    back = tuning.gains_from_unit(controller, tuning.unit_from_gains(controller, shipped))
    assert all(back[k] == pytest.approx(shipped[k], rel=1e-12) for k in back)


def test_corner_points():
    corners = sensitivity.corner_points([0.0, 1.0, 2.0], [0, 1, 3], [0.0, 200.0, 50.0])
    assert len(corners) == 8 and set(corners) == {(f, d, b) for f in (0.0, 2.0) for d in (0, 3) for b in (0.0, 200.0)}


def _cell(e_base, e_new):
    return sensitivity.compare_paired(e_base, e_new)


def test_winner_has_the_sign_of_the_difference():
    rng = np.random.default_rng(3)
    for _ in range(50):
        base = rng.uniform(5, 15, (3, 6))
        new = base * rng.uniform(0.7, 1.3) + rng.normal(0, 0.5, (3, 6))
        c = _cell(base, new)
        d = float(np.mean(new.mean(axis=1) - base.mean(axis=1)))
        m = c["mean_branches"]
        assert m["difference_N"]["mean"] == pytest.approx(d)
        assert m["winner"] == ("new" if d < 0 else "base")
        assert (m["relative_improvement"] > 0) == (d < 0)
        lo, hi = m["relative_improvement_ci"]
        assert lo <= m["relative_improvement"] <= hi
        assert m["significant"] == (lo > 0 or hi < 0)


# -- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize("args, option, value, allowed", [
    (["--friction-scales", "0,-1"], "--friction-scales", "-1", "[0, 100]"),
    (["--friction-scales", "1,nan"], "--friction-scales", "nan", "finite"),
    (["--friction-scales", "one"], "--friction-scales", "one", "comma-separated"),
    (["--delays", "1,-2"], "--delays", "-2", ">= 0"),
    (["--delays", "1.5"], "--delays", "1.5", "whole numbers"),
    (["--delays", "inf"], "--delays", "inf", "whole numbers"),
    (["--delays", "401"], "--delays", "401", "fewer than the run's 401"),   # --quick: 0.4 s, 401 steps
    (["--bandwidths", "-50"], "--bandwidths", "-50", ">= 0"),
    (["--bandwidths", "inf"], "--bandwidths", "inf", "finite"),
    (["--bandwidths", "2e6"], "--bandwidths", "2000000", "[0.0, 1000000.0]"),
    (["--seeds", "1"], "--seeds", "1", "2 .. 100"),
    (["--jobs", "-1"], "--jobs", "-1", f"0 .. {cluster.max_workers()}"),
    (["--jobs", "1000000"], "--jobs", "1000000", f"0 .. {cluster.max_workers()}"),
    (["--retune-budget", "1"], "--retune-budget", "1", ">= 2"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, runs_root, capsys, args, option, value, allowed):
    # in this process (a process each took ~2 s of start-up); the console script: below
    out = tmp_path / "never"
    refused(capsys, cli.main(["sensitivity", "--quick", "--out", str(out), *args]), option, value, allowed)
    nothing_written(runs_root, out)


def test_a_bad_option_exits_2_from_the_console_script(tmp_path):
    out = tmp_path / "never"
    r = subprocess.run([PUSUPU, "sensitivity", "--quick", "--out", str(out), "--seeds", "1"],
                       capture_output=True, text=True, timeout=120)
    assert_process_refused(r, "--seeds", "2 .. 100")
    assert not out.exists()


def test_delay_longer_than_the_whole_run_refused_in_process():
    with pytest.raises(InputError) as err:
        sensitivity.check_grid("1", "6000", "200", None)     # the circle is 5327 steps
    assert "--delays" in str(err.value) and "fewer than the run's 5327" in str(err.value)


# -- the command, as a user runs it -----------------------------------------------------------
def _paragraph_count(report: str, table_title: str) -> tuple[int, int]:
    m = re.search(rf"\*\*{table_title} .*?holds, .*? at (\d+) of (\d+) grid points", report)
    assert m, report
    return int(m.group(1)), int(m.group(2))


@pytest.mark.slow
def test_quick_two_point_grid_through_the_console_script(tmp_path):
    out = tmp_path / "sens"
    r = subprocess.run([PUSUPU, "sensitivity", "--quick", "--friction-scales", "0,2", "--delays", "1",
                        "--bandwidths", "50", "--seeds", "2", "--jobs", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["grid"] == {"friction_scales": [0.0, 2.0], "delays": [1], "bandwidths_hz": [50.0]}
    assert data["n_runs"] == len(data["runs"]) == 2 * 4 * 2
    assert all(run["steps"] == 401 and run["fault"] is None for run in data["runs"])
    report = (out / "report.md").read_text()
    for table, pos, base, new in compare.TABLES:
        cells = data["tables"][table]
        title = "Table III" if table == "table_iii" else "Table IV"
        assert set(cells) == {"friction0-delay1-bw50", "friction2-delay1-bw50"}
        for key, c in cells.items():
            # recomputed here from the per-run numbers (reference: numpy + scipy.stats)
            def e(force):
                return np.array([run["E_N"] for run in sorted(data["runs"], key=lambda x: x["seed"])
                                 if run["position_controller"] == pos and run["force_controller"] == force
                                 and sensitivity.point_key(run["point"]) == key])
            d = e(new).mean(axis=1) - e(base).mean(axis=1)
            low, high = scipy.stats.t.interval(0.95, 1, loc=d.mean(), scale=scipy.stats.sem(d))
            m = c["mean_branches"]
            assert m["difference_N"]["mean"] == pytest.approx(d.mean(), rel=1e-9)
            assert m["difference_N"]["ci_low"] == pytest.approx(low, rel=1e-9)
            assert m["difference_N"]["ci_high"] == pytest.approx(high, rel=1e-9)
            assert m["winner"] == ("new" if d.mean() < 0 else "base")
            # the report's row (in this table's section) names the winner the difference's sign gives
            section = report.split(f"## {title}: ")[1].split("\n## ")[0]
            row = next(line for line in section.splitlines() if line.startswith(f"| {key} |"))
            assert f"| {new if d.mean() < 0 else base}" in row
        # the paragraph's count is the count of points where the CI of the difference is below 0
        holds = sum(1 for c in cells.values() if c["mean_branches"]["difference_N"]["ci_high"] < 0)
        assert _paragraph_count(report, title) == (holds, 2)
    # the heat maps decode as images of a sensible size
    import matplotlib.image
    for table in ("table_iii", "table_iv"):
        img = matplotlib.image.imread(out / f"heatmap_{table}.png")
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 200
        assert f"heatmap_{table}.png" in report
        assert np.std(img[..., :3]) > 0.01        # not a blank canvas


@pytest.mark.slow
def test_retune_with_a_tiny_budget(tmp_path):
    """--retune on a one-point grid, budget 2 per controller on a 0.3 s tuning slice."""
    run_dir, result = sensitivity.run_sensitivity("2", "3", "50", seeds=2, jobs=1, quick=True, retune=True,
                                                  retune_budget=2, out=tmp_path / "rt")
    rt = result["retune"]
    assert rt["points"] == [[2.0, 3, 50.0]] and rt["budget"] == 2
    key = "friction2-delay3-bw50"
    assert set(rt["tunings"][key]) == {"pi", "fuzzy_pid", "fofpid"}
    for force, t in rt["tunings"][key].items():
        assert t["n_runs"] == 2 and t["best"]["J_N"] <= t["start"]["J_N"]
        assert t["shipped"]["inside_search_box"] and 0 < t["shipped"]["J_N"] < 1e6
    retuned = [r for r in rt["runs"] if r["gains"] == "retuned"]
    assert len(retuned) == 4 * 2
    # the plant the controllers were re-tuned on is the grid point's
    from pusupu_scenarios.scenario import load_robot_scenario
    sc = load_robot_scenario(str(run_dir / "retune" / f"tuning_waypoints-{key}.yaml"))
    assert sc.link.delay_periods == 3 and sc.plant_config.load_cell.bandwidth_hz == 50.0
    ref = load_robot_scenario("tuning_waypoints").plant_config.friction
    assert sc.plant_config.friction.rail_coulomb_N == tuple(2.0 * v for v in ref.rail_coulomb_N)
    report = (run_dir / "report.md").read_text()
    assert "**Re-tuned gains** (budget 2 per controller at 1 plants)" in report
    lower = sum(1 for t in rt["tunings"][key].values() if t["best"]["J_N"] < t["shipped"]["J_N"])
    assert f"than the shipped gains have on the same plant in {lower} of 3 tunings" in report
    changed = re.search(r"table_iii \(fuzzy_pid vs pi\): the winner and its significance change at (\d) of 1",
                        report)
    s, c = rt["shipped_tables"]["table_iii"][key]["mean_branches"], rt["tables"]["table_iii"][key]["mean_branches"]
    assert changed and int(changed.group(1)) == int((s["winner"], s["significant"]) != (c["winner"], c["significant"]))


def test_a_faulted_run_marks_its_point_not_compared(tmp_path):
    """aggregate and the heat map on made-up run results: one run of one point faulted."""
    points = [(0.0, 0, 0.0), (1.0, 0, 0.0)]
    specs = sensitivity.run_specs(points, 2, None)
    rng = np.random.default_rng(1)
    results = [{"fault": None, "E_N": list(rng.uniform(5, 10, 6))} for _ in specs]
    bad = next(i for i, s in enumerate(specs) if s.point == points[1] and s.force_controller == "pi")
    results[bad] = {"fault": {"node": "plant", "reason": "branch force 3100 N", "step": 7, "t_s": 0.007}}
    tables = sensitivity.aggregate(specs, results, points)
    c = tables["table_iii"]["friction1-delay0-bw0"]
    assert "mean_branches" not in c and "plant: branch force 3100 N at step 7" in c["not_compared"][0]
    assert "mean_branches" in tables["table_iv"]["friction1-delay0-bw0"]    # PI is not in Table IV
    text = sensitivity.table_paragraph("table_iii", tables["table_iii"], "shipped")
    assert "Not compared (a run faulted) at 1: friction x1 (delay 0/ideal)" in text
    grid = {"friction_scales": [0.0, 1.0], "delays": [0], "bandwidths_hz": [0.0]}
    png = sensitivity.heat_map(tmp_path / "h.png", "table_iii", tables["table_iii"], grid)
    import matplotlib.image
    assert matplotlib.image.imread(png).shape[0] > 100


def test_retune_paragraph_and_exit_code_count_faults_of_the_retuned_runs(tmp_path, monkeypatch):
    points = [(1.0, 1, 200.0)]
    specs = sensitivity.run_specs(points, 2, None)
    rng = np.random.default_rng(2)
    ok = [{"fault": None, "E_N": list(rng.uniform(5, 10, 6))} for _ in specs]
    faulty = [dict(r) for r in ok]
    i = next(i for i, s in enumerate(specs) if s.force_controller == "fuzzy_pid" and s.position_controller == "imc")
    faulty[i] = {"fault": {"node": "plant", "reason": "overload", "step": 3, "t_s": 0.003}}
    shipped, retuned = sensitivity.aggregate(specs, ok, points), sensitivity.aggregate(specs, faulty, points)
    key = "friction1-delay1-bw200"
    rt = {"budget": 4, "points": [list(points[0])], "tables": retuned, "shipped_tables": shipped,
          "tunings": {key: {c: {"best": {"J_N": j}, "shipped": {"J_N": 2.0}} for c, j in
                            (("pi", 1.0), ("fuzzy_pid", 3.0), ("fofpid", 1.5))}},
          "runs": [dict(r, point=list(points[0])) for r in faulty]}
    text = sensitivity.retune_paragraph(rt)
    assert "lower tuning cost J than the shipped gains have on the same plant in 2 of 3 tunings" in text
    assert f"table_iv (fofpid vs fuzzy_pid): the winner and its significance change at 0 of 0 plants; " \
           f"not compared (a run faulted) at {key}." in text
    assert "table_iii (fuzzy_pid vs pi): the winner and its significance change at 0 of 1 plants" in text

    def fake(*args, **kwargs):
        return tmp_path, {"tables": shipped, "runs": [], "retune": rt, "wall_time_s": 1.0}
    monkeypatch.setattr(sensitivity, "run_sensitivity", fake)
    from pusupu.cli import main
    assert main(["sensitivity", "--retune"]) == 1
