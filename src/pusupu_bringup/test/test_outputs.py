"""What the jobs write: nothing is ever overwritten (every ``--out`` is a new or empty folder,
or for ``pusupu report`` a new file, checked before anything runs: exit 2 naming the path
and what is allowed) and nothing is left half written (each file goes to a temporary
name in its folder and is renamed when whole: on a full disk or past a file-size limit
no empty or partial file is left, and the job names every file it could not write).

The full disk is a real one: a small tmpfs mounted inside the test (skipped, saying why,
where mounting is refused); the file-size limit is RLIMIT_FSIZE in a child process."""
from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest

from pusupu import cli

from pusupu_common import runs

from pusupu_experiments import tuning
from pusupu_common.validation import InputError

from pusupu_testing.refusals import nothing_written, refused
from pusupu_testing.scenarios import SHORT, write_scenario
from pusupu_testing.small_fs import file_size_limited, fill, leftovers, tmpfs
from pusupu_testing.commands import run_console

SIMULATE_FILES = {"summary.json", "signals.npz", "position_errors.png", "branch_forces.png",
                  "branch_force_errors.png"}


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    return write_scenario(tmp_path_factory.mktemp("scenario"), "short", SHORT)


@pytest.fixture(scope="module")
def sim_run(short, tmp_path_factory):
    """A ``pusupu simulate`` folder of SHORT, as the command writes it (``cli.main`` in
    this process: the folder is the same; the console script's own runs are below)."""
    out = tmp_path_factory.mktemp("sim") / "run"
    assert cli.main(["simulate", "--scenario", str(short), "--out", str(out)]) == 0
    return out


def pusupu(*args, root: Path, **kw) -> subprocess.CompletedProcess:
    return run_console(*args, runs=root, timeout=600, **kw)


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --------------------------------------------------------------------------- the shared helpers

def test_write_atomic_leaves_the_old_file_or_nothing(tmp_path):
    """A write that fails half way (the disk full after 1000 bytes) leaves the file as it
    was, or absent, and no temporary file; NotWritten names it and keeps the errno."""
    def half_then_full(f):
        f.write(b"x" * 1000)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    old = tmp_path / "summary.json"
    old.write_text('{"kept": true}\n')
    with pytest.raises(runs.NotWritten) as info:
        runs.write_atomic(old, half_then_full)
    assert info.value.errno == errno.ENOSPC and info.value.paths == [old] and str(old) in str(info.value)
    assert old.read_text() == '{"kept": true}\n'
    with pytest.raises(runs.NotWritten):
        runs.write_atomic(tmp_path / "new.png", half_then_full)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    # whole writes: bytes, text, a writer; replaced by default
    assert runs.write_atomic(old, "new\n").read_text() == "new\n"
    assert runs.write_atomic(tmp_path / "b.bin", lambda f: f.write(b"\x00\x01")).read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.bin", "summary.json"]


def test_write_atomic_without_replace_never_replaces(tmp_path):
    f = tmp_path / "report.html"
    f.write_text("mine\n")
    with pytest.raises(runs.NotWritten) as info:
        runs.write_atomic(f, "theirs\n", replace=False)
    assert isinstance(info.value.cause, FileExistsError) and f.read_text() == "mine\n"
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]
    assert runs.write_free_name(tmp_path, "report", ".html", "second\n").name == "report-2.html"
    assert f.read_text() == "mine\n" and (tmp_path / "report-2.html").read_text() == "second\n"


@pytest.mark.parametrize("where", ["file", "folder", "dangling_link", "no_folder", "under_file", "proc", "sys"])
def test_new_file_refuses_what_is_not_a_new_file(tmp_path, where):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me\n")
    (tmp_path / "dir").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    path = {"file": a_file, "folder": tmp_path / "dir", "dangling_link": tmp_path / "link",
            "no_folder": tmp_path / "missing" / "r.html", "under_file": a_file / "r.html",
            "proc": Path("/proc/pusupu-test.html"), "sys": Path("/sys/pusupu-test.html")}[where]
    with pytest.raises(InputError, match="new file") as info:
        runs.new_file("--out", path)
    assert str(path) in str(info.value)
    assert a_file.read_text() == "keep me\n" and not (tmp_path / "nowhere").exists()


# --------------------------------------------------------------------------- every --out

def _out_command(command: str, out: Path, short: Path, sim_run: Path) -> int:
    argv = {"simulate": ["simulate", "--scenario", str(short)],
            "run": ["run", "--scenario", str(short), "--no-progress"],
            "dou": ["dou"], "compare": ["compare", "--quick"], "sensitivity": ["sensitivity", "--quick"],
            "analyze": ["analyze", str(sim_run)], "report": ["report", str(sim_run)]}
    if command == "tuning":
        return tuning.main(["--scenario", str(short), "--controllers", "pi", "--budget", "2", "--explore", "0",
                            "--duration", "0.05", "--out", str(out)])
    return cli.main([*argv[command], "--out", str(out)])


@pytest.mark.parametrize("where", ["non_empty_folder", "existing_file"])
@pytest.mark.parametrize("command", ["simulate", "run", "dou", "compare", "sensitivity", "analyze", "tuning",
                                     "report"])
def test_no_out_overwrites_anything(tmp_path, runs_root, capsys, short, sim_run, command, where):
    """Every command's ``--out``: an existing file, or a folder with something in it, is
    refused (exit 2, the path named) and left as it was; nothing is written anywhere."""
    folder = tmp_path / "full"
    folder.mkdir()
    (folder / "summary.json").write_text('{"mine": 1}\n')
    out = folder if where == "non_empty_folder" else folder / "summary.json"
    if command == "report" and where == "non_empty_folder":
        out = folder          # a folder is not a new file either
    before, sim_before = tree(folder), tree(sim_run)
    code = _out_command(command, out, short, sim_run)
    refused(capsys, code, "--out", str(out))
    assert tree(folder) == before and tree(sim_run) == sim_before
    nothing_written(runs_root)


def test_report_out_of_the_runs_own_summary_is_refused(sim_run, tmp_path, capsys):
    """``pusupu report RUN --out RUN/summary.json``, as the issue typed it: exit 2 and the
    summary as it was."""
    before = tree(sim_run)
    r = pusupu("report", sim_run, "--out", sim_run / "summary.json", root=tmp_path / "runs")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert str(sim_run / "summary.json") in r.stderr and "nothing is overwritten" in r.stderr
    assert tree(sim_run) == before


@pytest.mark.parametrize("where", ["proc", "read_only"])
def test_report_out_that_cannot_be_written_exits_2(sim_run, tmp_path, capsys, where):
    if where == "proc":
        out = Path("/proc/pusupu-report.html")
        code = cli.main(["report", str(sim_run), "--out", str(out)])
    else:
        with tmpfs(tmp_path / "ro", read_only=True) as ro:
            out = ro / "r.html"
            code = cli.main(["report", str(sim_run), "--out", str(out)])
    refused(capsys, code, "--out", str(out), "new file")


def test_report_by_default_never_replaces_the_runs_report(sim_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for p in sim_run.iterdir():
        (run / p.name).write_bytes(p.read_bytes())
    assert cli.main(["report", str(run)]) == 0
    first = (run / "report.html").read_bytes()
    assert cli.main(["report", str(run)]) == 0
    assert (run / "report.html").read_bytes() == first and (run / "report-2.html").is_file()
    assert f"report: {run / 'report-2.html'}" in capsys.readouterr().out


# --------------------------------------------------------------------------- a full disk

def test_simulate_on_a_full_disk_leaves_nothing_truncated_and_names_what_was_lost(short, tmp_path, runs_root,
                                                                                 capsys):
    """In process (``cli.main``): a full disk is the same to the command in any process
    (the file-size limit below needs its own process)."""
    with tmpfs(tmp_path / "disk", 1 << 20) as disk:
        fill(disk)
        out = disk / "run"
        code = cli.main(["simulate", "--scenario", str(short), "--out", str(out)])
        std = capsys.readouterr()
        assert code == 1, std.err[-3000:]
        assert "Traceback" not in std.err and f"run folder: {out}" in std.out
        assert "the disk is full" in std.err
        for name in SIMULATE_FILES:
            assert str(out / name) in std.err, (name, std.err)
        assert leftovers(disk) == [] and not any(out.iterdir()), sorted(out.iterdir())


def test_simulate_past_a_file_size_limit_keeps_what_fits(short, sim_run, tmp_path):
    """RLIMIT_FSIZE between the summary's size and the smallest other file's: the summary
    is written whole and names the files not written; those are absent, not cut."""
    sizes = {p.name: p.stat().st_size for p in sim_run.iterdir()}
    assert set(sizes) == SIMULATE_FILES
    limit = sizes["summary.json"] + 4096                  # room for the files_not_written key
    assert min(v for k, v in sizes.items() if k != "summary.json") > limit, sizes     # the test's premise
    out = tmp_path / "run"
    r = pusupu("simulate", "--scenario", short, "--out", out, root=tmp_path / "runs",
               preexec_fn=file_size_limited(limit))
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr[-3000:]
    assert {p.name for p in out.iterdir()} == {"summary.json"}
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["files_not_written"]) == SIMULATE_FILES - {"summary.json"}
    assert summary["figures"] == []
    for name in SIMULATE_FILES - {"summary.json"}:
        assert str(out / name) in r.stderr
    assert summary["branch_force_error_N"] == json.loads((sim_run / "summary.json").read_text())[
        "branch_force_error_N"]


def test_report_and_analyze_on_a_full_disk(sim_run, tmp_path, runs_root, capsys):
    """In process (``cli.main``), as the simulate case above."""
    with tmpfs(tmp_path / "disk", 1 << 20) as disk:
        fill(disk)
        code = cli.main(["report", str(sim_run), "--out", str(disk / "r.html")])
        err = capsys.readouterr().err
        assert code == 1 and "Traceback" not in err, err[-3000:]
        assert f"not written: {disk / 'r.html'}" in err and not (disk / "r.html").exists()
        code = cli.main(["analyze", str(sim_run), "--out", str(disk / "a")])
        err = capsys.readouterr().err
        assert code == 1 and "Traceback" not in err, err[-3000:]
        for name in ("summary.json", "position_errors.png", "branch_forces.png", "branch_force_errors.png"):
            assert str(disk / "a" / name) in err, (name, err)
        assert leftovers(disk) == []
