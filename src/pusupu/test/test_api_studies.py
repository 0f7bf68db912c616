"""The API's study and playback functions as a script author calls them: ``compare``,
``sensitivity`` and ``replay`` give what their commands give, and print nothing."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

import pusupu
from pusupu import cli
from pusupu_experiments.compare import CONDITIONS, TABLES
from pusupu_testing.replay_bag import listener_args, make_bag

pytestmark = pytest.mark.slow


def test_compare_gives_the_commands_tables_and_prints_nothing(tmp_path, capsys):
    study = pusupu.compare(quick=True, out=tmp_path / "api", jobs=0)
    printed = capsys.readouterr()
    assert printed.out == "" and printed.err == ""
    assert study.exit_code == 0 and study.run_dir == tmp_path / "api" and study.report.is_file()
    assert study.data == json.loads((tmp_path / "api" / "compare.json").read_text())
    assert cli.main(["compare", "--quick", "--jobs", "0", "--out", str(tmp_path / "cli")]) == 0
    by_cli = json.loads((tmp_path / "cli" / "compare.json").read_text())
    for table, *_ in TABLES:
        for cond in CONDITIONS:
            got, want = study.data["tables"][table][cond], by_cli["tables"][table][cond]
            assert got["E_new_N"] == want["E_new_N"] and got["E_base_N"] == want["E_base_N"], (table, cond)
            assert got["verdict"] == want["verdict"], (table, cond)


def test_sensitivity_of_one_plant_point_prints_nothing(tmp_path, capsys):
    study = pusupu.sensitivity(friction_scales=(1.0,), delays=(1,), bandwidths_hz=(0.0,), seeds=2, quick=True,
                               out=tmp_path / "s", jobs=0)
    printed = capsys.readouterr()
    assert printed.out == "" and printed.err == "", printed.err[-500:]
    assert study.exit_code == 0 and study.report.is_file()
    assert study.data == json.loads((tmp_path / "s" / "sensitivity.json").read_text())
    assert study.data["grid"] == {"friction_scales": [1.0], "delays": [1], "bandwidths_hz": [0.0]}
    assert study.data["seeds"] == 2


def test_replay_from_a_script_delivers_the_bag_byte_for_byte(tmp_path, spawn, ros_env):
    expected = make_bag(tmp_path / "bag")
    out = tmp_path / "received.json"
    listener = spawn([sys.executable, "-m", "pusupu_testing.replay_listener", str(out), *listener_args()],
                     stdout=subprocess.PIPE, text=True)
    assert listener.stdout.readline().strip() == "listening"
    script = ("import sys, pusupu; "
              f"r = pusupu.replay({str(tmp_path / 'bag')!r}, rate=0, wait_for_subscribers=1); "
              "sys.stderr.write(repr((r.published, r.unacknowledged, r.play_s > 0))); sys.exit(r.exit_code)")
    player = spawn([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stdout, stderr = player.communicate(timeout=180)
    assert player.returncode == 0, stderr[-2000:]
    assert stdout == ""                       # the library prints nothing
    assert stderr == repr((sum(map(len, expected.values())), [], True))
    os.kill(listener.pid, signal.SIGINT)
    assert listener.wait(timeout=60) == 0
    got = {t: [bytes.fromhex(h) for h in v] for t, v in json.loads(out.read_text())["messages"].items()}
    for topic, msgs in expected.items():
        assert got[topic] == [d for _, d in msgs], topic
