"""Damaged bags: a finished bag cut at every byte offset, read strictly (a clear error
naming the file, the offset and the record) and with recover=True (every message of
every intact chunk, nothing else); the bag of a SIGKILLed writer; and `pusupu bag
repair` run as a user runs it, on those and on bad input."""
from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

import pusupu_bag as bag
from pusupu_bag import BagWriter, repair_bag
from pusupu_common.validation import InputError

from pusupu_testing.commands import run_console
from pusupu_testing.in_process import run_main
from pusupu_testing.two_readers import assert_bags_read_alike, rosbags_messages

N_JS, N_DIAG = 24, 6


def _js(k: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = ["axis_1", "axis_2"]
    m.position = [0.001 * k, -0.5 * k]
    m.velocity = [1.0, -1.0]          # no empty float64 array (see pusupu_testing.bag_crash_writer)
    m.effort = [float(k), 3.0]
    return m


def _diag(k: int) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(level=b"\x00", name=f"s{k}", message="ok")])


def small_bag(d: Path) -> Path:
    """A finished bag of several small chunks on two topics."""
    with BagWriter(d, chunk_size_bytes=600, flush_period_s=1e9) as w:
        w.add_topic("/js", "sensor_msgs/msg/JointState")
        w.add_topic("/diag", "diagnostic_msgs/msg/DiagnosticArray")
        for k in range(N_JS):
            w.write("/js", serialize_message(_js(k)), k * 1_000_000)
            if k % 4 == 0:
                w.write("/diag", serialize_message(_diag(k // 4)), k * 1_000_000)
    return d / f"{d.name}_0.mcap"


def chunk_ends_and_counts(path: Path) -> list[tuple[int, int]]:
    """(end offset, messages) of each chunk in file order, by mcap's own readers: offsets
    from the summary's chunk indexes, messages from its stream reader's chunks."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    with open(path, "rb") as f:
        idx = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(idx) == len(chunks)
    return [(c.chunk_start_offset + c.chunk_length, sum(isinstance(r, Message) for r in breakup_chunk(ch)))
            for c, ch in zip(idx, chunks)]


def _positions(contents) -> list:
    return [list(m.position) for _, m in contents.messages.get("/js", [])]


@pytest.mark.slow
def test_truncated_at_every_offset(tmp_path):
    src = small_bag(tmp_path / "full")
    data = src.read_bytes()
    per_chunk = chunk_ends_and_counts(src)
    assert len(per_chunk) >= 4
    full = bag.read_bag_contents(src)
    assert len(full.messages["/js"]) == N_JS and len(full.messages["/diag"]) == N_DIAG
    all_positions = _positions(full)

    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data)
    for n in reversed(range(len(data))):        # every length, each cut from the one before
        os.truncate(cut, n)
        with pytest.raises(bag.BagDamagedError) as info:
            bag.read_bag(cut)
        err = info.value
        assert isinstance(err, InputError) and str(cut) in str(err) and err.file == str(cut)
        assert 0 <= err.offset <= n and err.record and err.problem, (n, str(err))
        if n < 8:
            assert err.offset == 0 and err.record == "magic"
            with pytest.raises(bag.BagDamagedError):
                bag.read_bag(cut, recover=True)
            continue
        got = bag.read_bag_contents(cut, recover=True)
        assert got.truncated and got.damage[0].offset == err.offset and str(cut) in got.error
        # exactly the messages of the chunks that end before the cut, values intact
        want = sum(k for end, k in per_chunk if end <= n)
        assert sum(got.counts().values()) == want == err.intact_messages, (n, got.counts(), want)
        assert _positions(got) == all_positions[:len(_positions(got))]


def test_damaged_chunk_is_named_and_skipped(tmp_path):
    src = small_bag(tmp_path / "full")
    with open(src, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = bytearray(src.read_bytes())
    second = chunks[1]
    data[second.chunk_start_offset + second.chunk_length - 3] ^= 0xFF       # inside its compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(bag.BagDamagedError) as info:
        bag.read_bag(bad)
    assert info.value.offset == second.chunk_start_offset and info.value.record == "chunk record"
    got = bag.read_bag_contents(bad, recover=True)
    first = chunk_ends_and_counts(src)[0][1]
    assert sum(got.counts().values()) == first > 0


def test_chunk_with_an_impossible_data_length_is_damage(tmp_path):
    """A chunk whose data length field says 2**63 bytes (a hostile or damaged file): named
    as damage of that chunk, not an OverflowError from deep inside the record parser."""
    import struct
    src = small_bag(tmp_path / "full")
    with open(src, "rb") as f:
        first = min(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = bytearray(src.read_bytes())
    # the chunk's body: start and end time, uncompressed size, CRC, compression string, data length
    at = first.chunk_start_offset + 9 + 8 + 8 + 8 + 4
    at += 4 + struct.unpack_from("<I", data, at)[0]
    struct.pack_into("<Q", data, at, 2**63)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(bag.BagDamagedError) as info:
        bag.read_bag(bad)
    assert info.value.offset == first.chunk_start_offset and info.value.record == "chunk record"
    got = bag.read_bag_contents(bad, recover=True)
    assert got.truncated and sum(got.counts().values()) == 0


def test_not_an_mcap_file(tmp_path):
    f = tmp_path / "x.mcap"
    f.write_bytes(b"this is not a bag at all" * 4)
    for recover in (False, True):
        with pytest.raises(bag.BagDamagedError, match="not an MCAP file"):
            bag.read_bag(f, recover=recover)


def _kill_writer_after_flushes(d: Path, total: int, every: int) -> int:
    p = subprocess.Popen([sys.executable, "-m", "pusupu_testing.bag_crash_writer", str(d), str(total), str(every)],
                         stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        flushed, line = 0, ""
        for line in p.stdout:                # blocks until the writer says it is done
            line = line.strip()
            if line.startswith("flushed"):
                flushed = int(line.split()[1])
            if line == "done":
                break
        assert line == "done", f"writer stopped early ({line!r})"
    finally:
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    assert p.returncode == -signal.SIGKILL
    return flushed


def test_sigkilled_writer_leaves_a_finished_bag(tmp_path):
    """Killed with messages in its open chunk: the file is a finished MCAP (summary and
    footer of the last flush) that mcap (seeking and not), rosbags and our strict reader
    open, with every flushed message."""
    d = tmp_path / "crash"
    flushed = _kill_writer_after_flushes(d, 1000, 300)
    assert flushed == 900
    mcap_path = d / "crash_0.mcap"
    assert bag.has_summary(mcap_path)
    want = [k * 1_000_000 for k in range(flushed)]
    with open(mcap_path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_summary().statistics.message_count == flushed
        assert [m.log_time for _, _, m, _ in r.iter_decoded_messages()] == want
    with open(mcap_path, "rb") as f:                       # linear, log-time order (mcap's default)
        assert [m.log_time for _, _, m in NonSeekingReader(f, validate_crcs=True).iter_messages()] == want
    ours = bag.read_bag(d)
    assert [t for t, _ in ours["/joint_states"]] == want
    assert list(ours["/joint_states"][-1][1].position) == [flushed - 1.0, -(flushed - 1.0)]
    assert assert_bags_read_alike(ours, rosbags_messages(d)) == flushed
    assert bag.read_metadata(d)["message_count"] == flushed


def test_sigkilled_mid_write_is_recovered_and_repaired(tmp_path):
    """A kill during a chunk's write leaves that chunk cut (and stale bytes of the old
    trailer after it): the strict reader names the cut chunk, recover reads the chunks
    before it, repair writes a complete bag of them."""
    d = tmp_path / "crash"
    _kill_writer_after_flushes(d, 700, 300)
    with open(d / "crash_0.mcap", "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    last = chunks[-1]
    data = (d / "crash_0.mcap").read_bytes()
    cut_at = last.chunk_start_offset + last.chunk_length // 2
    # as a partial pwrite over the previous trailer would: the new chunk's first half, then old bytes
    stale = b"\x0f" + bytes(range(256)) * 8
    (d / "crash_0.mcap").write_bytes(data[:cut_at] + stale)
    with pytest.raises(bag.BagDamagedError) as info:
        bag.read_bag(d)
    assert info.value.offset == last.chunk_start_offset and info.value.record == "chunk record"
    got = bag.read_bag_contents(d, recover=True)
    assert got.counts() == {"/joint_states": 300}
    res = repair_bag(d)
    assert res.counts == {"/joint_states": 300} and not res.complete_before
    assert [t for t, _ in bag.read_bag(res.out)["/joint_states"]] == [k * 1_000_000 for k in range(300)]


# --------------------------------------------------------------------------- the command

def _pusupu(*args, timeout=120) -> subprocess.CompletedProcess:
    return run_console(*args, timeout=timeout)


def _pusupu_here(*args) -> subprocess.CompletedProcess:
    """The same through ``cli.main`` in this process: for the refusals, which come before
    anything is read or written (the console script's runs: the repair commands above)."""
    from pusupu import cli
    return run_main(cli.main, list(args))


def _digest(d: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())}


def _check_complete(out: Path, want: dict[str, list]) -> None:
    """A complete bag: mcap's seeking reader with the summary, rosbags, metadata.yaml counts
    and times, and the same values as ``want`` (the intact messages)."""
    files = list(out.glob("*.mcap"))
    assert len(files) == 1 and (out / "metadata.yaml").is_file()
    with open(files[0], "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        summ = r.get_summary()
        assert summ is not None and summ.chunk_indexes and summ.statistics.message_count == sum(map(len, want.values()))
        seeking = {}
        for _, ch, m, dec in r.iter_decoded_messages():
            seeking.setdefault(ch.topic, []).append((m.log_time, dec))
    ours = bag.read_bag(out)                                   # strict: no damage left
    assert {t: [x for x, _ in v] for t, v in ours.items()} == {t: [x for x, _ in v] for t, v in want.items()}
    assert_bags_read_alike(ours, want)
    assert_bags_read_alike(seeking, rosbags_messages(out))
    meta = bag.read_metadata(out)
    times = [t for v in want.values() for t, _ in v]
    assert meta["message_count"] == len(times) and meta["relative_file_paths"] == [files[0].name]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert meta["duration"]["nanoseconds"] == max(times) - min(times)
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {t: len(v) for t, v in want.items()}


def test_repair_command_on_a_truncated_bag(tmp_path):
    src_dir = tmp_path / "run" / "bag"
    src = small_bag(src_dir)
    data = src.read_bytes()
    with open(src, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    src.write_bytes(data[:chunks[2].chunk_start_offset + 5])      # cut inside the third chunk
    before = _digest(src_dir)
    intact = bag.read_bag_contents(src_dir, recover=True)
    assert 0 < sum(intact.counts().values()) < N_JS + N_DIAG

    r = _pusupu("bag", "repair", src_dir)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "run" / "bag-repaired"
    assert str(out) in r.stdout and "damaged" in r.stdout
    assert _digest(src_dir) == before                          # the original is untouched
    _check_complete(out, intact.messages)
    assert bag.read_metadata(out)["custom_data"] == bag.read_metadata(src_dir)["custom_data"]

    # into an explicit, non-empty folder: refused, nothing changed
    r = _pusupu("bag", "repair", src_dir, "--out", out)
    assert r.returncode == 2 and "output folder" in r.stderr and "Traceback" not in r.stderr

    # in place, when asked
    r = _pusupu("bag", "repair", src_dir, "--in-place")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in src_dir.parent.iterdir()) == ["bag", "bag-repaired"]
    _check_complete(src_dir, intact.messages)


def test_repair_command_on_a_killed_recorder_bag(tmp_path):
    d = tmp_path / "crash"
    _kill_writer_after_flushes(d, 500, 200)
    (d / "crash_0.mcap").write_bytes((d / "crash_0.mcap").read_bytes()[:-40])   # and cut in its summary
    intact = bag.read_bag_contents(d, recover=True)
    assert intact.truncated and intact.counts() == {"/joint_states": 400}
    out = tmp_path / "fixed"
    r = _pusupu("bag", "repair", d, "--out", out)
    assert r.returncode == 0, r.stderr
    _check_complete(out, intact.messages)


def test_repair_command_refuses_bad_input(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    notmcap = tmp_path / "notmcap"
    notmcap.mkdir()
    (notmcap / "notmcap_0.mcap").write_text("hello, not an MCAP file\n")
    cases = {tmp_path / "no_such_bag": "an existing bag directory",
             empty: "at least one .mcap file",
             notmcap: "not an MCAP file"}
    for src, says in cases.items():
        listing = sorted(p.name for p in tmp_path.iterdir())
        r = _pusupu_here("bag", "repair", src)
        assert r.returncode == 2, (src, r.stdout, r.stderr)
        assert says in r.stderr and str(src) in r.stderr and "Traceback" not in r.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == listing          # nothing written
    r = _pusupu_here("bag", "repair", notmcap, "--out", tmp_path / "x", "--in-place")
    assert r.returncode == 2 and not (tmp_path / "x").exists()


@pytest.fixture
def read_only_dir(tmp_path):
    """A folder on a read-only filesystem (a tmpfs mounted read-only; root only) or,
    for other users, one without write permission."""
    d = tmp_path / "ro"
    d.mkdir()
    if os.geteuid() != 0:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
        return
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(d)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"mounting a read-only tmpfs is not permitted here: {r.stderr.strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], check=True)


def test_repair_refuses_an_out_where_nothing_can_be_written(tmp_path, read_only_dir):
    small_bag(tmp_path / "bag")
    a_file = tmp_path / "a_file"
    a_file.write_text("not a folder\n")
    for out in (a_file / "out", Path("/proc/pusupu_repair/out"), read_only_dir / "out", read_only_dir):
        listing = sorted(p.name for p in tmp_path.iterdir())
        r = _pusupu_here("bag", "repair", tmp_path / "bag", "--out", out)
        assert r.returncode == 2, (out, r.stderr)
        assert f"output folder = '{out}'" in r.stderr and "can be created and written" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == listing
        assert out == read_only_dir or not out.exists()


def _repair_with_file_size_limit(args, limit_bytes: int) -> subprocess.CompletedProcess:
    """`pusupu bag repair` where no file may grow past ``limit_bytes`` (RLIMIT_FSIZE: a
    write beyond it fails with EFBIG, as one on a full disk fails with ENOSPC)."""
    import resource

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)      # a failing write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    exe = shutil.which("pusupu") or str(Path(sys.executable).parent / "pusupu")
    return subprocess.run([exe, "bag", "repair", *map(str, args)], capture_output=True, text=True, timeout=120,
                          env=os.environ.copy(), preexec_fn=limit)


def test_repair_that_cannot_write_leaves_nothing_half_written(tmp_path):
    d = tmp_path / "crash"
    _kill_writer_after_flushes(d, 700, 300)
    before = _digest(d)
    size = (d / "crash_0.mcap").stat().st_size
    out = tmp_path / "fixed"
    r = _repair_with_file_size_limit([d, "--out", out], size // 3)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert "writing the repaired bag failed after" in r.stderr and "nothing of it was kept" in r.stderr, r.stderr
    assert not out.exists() and _digest(d) == before
    # into an empty folder of the user's: left empty
    out.mkdir()
    r = _repair_with_file_size_limit([d, "--out", out], size // 3)
    assert r.returncode == 1 and f"{out} left empty" in r.stderr and list(out.iterdir()) == []
    # in place: the original as it was, no temporary folder left
    r = _repair_with_file_size_limit([d, "--in-place"], size // 3)
    assert r.returncode == 1 and "the original bag is unchanged" in r.stderr, r.stderr
    assert _digest(d) == before and sorted(p.name for p in tmp_path.iterdir()) == ["crash", "fixed"]
    # with room, the same command writes the bag
    r = _repair_with_file_size_limit([d, "--out", out], 10 * size)
    assert r.returncode == 0, r.stderr
    assert bag.read_bag_contents(out).counts() == bag.read_bag_contents(d, recover=True).counts() == {
        "/joint_states": 600}
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]       # no temporary name left
