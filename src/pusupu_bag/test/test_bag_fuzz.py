"""Mutated bags through every reader of this package: seeded byte flips, truncations,
extreme values in the summary's and footer's fields, swapped words and lines, in the
MCAP file and in metadata.yaml. Each reader either reads the bag or refuses it with an
InputError (exit 2 at the command line, naming the file); never another exception; and
the fast scanner yields the messages mcap's own reader yields of them. And
a bag replay accepted (open_bag, select, check_selection) then plays to its end: the
playback cannot fail half-way.

In process through the reader functions and the commands' main (a few hundred cases
in all, a few seconds), and a few of the refused ones again as a user runs them."""
from __future__ import annotations

import os
import random
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader
from mcap.records import Channel, Message
from rclpy.serialization import serialize_message

import pusupu_bag as bag

from pusupu import cli

from pusupu_bag_transport import player as replay
from pusupu_bag import BagWriter, message_definition, repair_bag
from pusupu_ros import lockstep as ls
from pusupu_common.validation import InputError

JS, DIAG, CLOCK = ls.TOPIC_JOINT_STATES, ls.TOPIC_DIAGNOSTICS, ls.TOPIC_CLOCK
N_STEPS = 40


def _valid_bag(d: Path) -> Path:
    """A small bag as a run writes it: /clock, the plant's joint states in its lockstep
    layout and a few /diagnostics, in chunks of a few messages (zstd)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rosgraph_msgs.msg import Clock
    tpl = ls.template_of(JS)
    with BagWriter(d, chunk_size_bytes=700, flush_period_s=1e9) as w:
        w.add_topic(CLOCK, "rosgraph_msgs/msg/Clock")
        w.add_topic(JS, "sensor_msgs/msg/JointState")
        w.add_topic(DIAG, "diagnostic_msgs/msg/DiagnosticArray")
        for k in range(N_STEPS):
            t = k * 1_000_000
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t, 10**9)
            w.write(CLOCK, serialize_message(c), t)
            w.write(JS, tpl.encode(0, t, [0.001 * k] * 6, [0.0] * 6, [float(k)] * 6), t)
            if k % 10 == 0:
                w.write(DIAG, serialize_message(DiagnosticArray(status=[DiagnosticStatus(name=f"s{k}")])), t)
    return d


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    return _valid_bag(tmp_path_factory.mktemp("valid") / "bag")


def _spec():
    tpl = ls.template_of(JS)
    return bag.TopicColumns(JS, "sensor_msgs/msg/JointState",
                            {"position": bag.FieldColumn(("position",), 6), "effort": bag.FieldColumn(("effort",), 6)},
                            bag.CdrLayout(tpl.length, tpl.fixed_bytes, dict(tpl.field_offsets)))


DEFINITIONS = {JS: ("sensor_msgs/msg/JointState", message_definition("sensor_msgs/msg/JointState")),
               DIAG: ("diagnostic_msgs/msg/DiagnosticArray", message_definition("diagnostic_msgs/msg/DiagnosticArray"))}


def _outcome(fn) -> str:
    """'ok' or 'refused' (InputError); any other exception fails the test."""
    try:
        fn()
    except InputError:
        return "refused"
    return "ok"


def read_everything(path: Path, out: Path | None = None) -> dict[str, str]:
    """Every reader on the bag ``path``; what each did."""
    got = {
        "read_bag": _outcome(lambda: bag.read_bag(path)),
        "recover": _outcome(lambda: bag.read_bag(path, recover=True)),
        "columns": _outcome(lambda: bag.read_columns(path, [_spec()], decoded=[DIAG], definitions=DEFINITIONS)),
        "columns_recover": _outcome(lambda: bag.read_columns(path, [_spec()], decoded=[DIAG], recover=True,
                                                             definitions=DEFINITIONS, fast=False)),
    }

    def play():
        info = replay.open_bag(path)
        sel = replay.select(info)
        replay.check_selection(info, sel)
        got["replay"] = "checked"
        # accepted: the playback's reader must then go through to the end, whatever the file holds
        return sum(1 for _ in replay.iter_messages(info, sel))
    got["replay"] = _outcome(play).replace("ok", "played")
    if out is not None:
        def repair():
            res = repair_bag(path, out)
            assert sum(bag.read_bag_contents(res.out).counts().values()) == res.message_count
        got["repair"] = _outcome(repair)
    return got


def test_the_valid_bag_reads_everywhere(valid, tmp_path):
    got = read_everything(valid, tmp_path / "out")
    assert set(got.values()) == {"ok", "played"}, got


# --------------------------------------------------------------------------- the MCAP file

def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the file's top-level records."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, n = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, n))
        pos += 9 + n
        if op == 0x02:
            break
    return out


def mutate_mcap(data: bytes, rnd: random.Random) -> tuple[str, bytes]:
    b = bytearray(data)
    kind = rnd.choice(["flip", "flip", "flips", "truncate", "u64", "u64", "swap", "length"])
    records = _records(data)
    if kind == "flip":
        i = rnd.randrange(len(b))
        b[i] ^= rnd.randrange(1, 256)
    elif kind == "flips":
        for _ in range(rnd.randint(2, 8)):
            b[rnd.randrange(len(b))] = rnd.randrange(256)
    elif kind == "truncate":
        b = b[:rnd.randrange(len(b))]
    elif kind == "u64":            # an offset, time, count or length of a record set to an extreme
        pos, _, n = rnd.choice(records[len(records) // 2:])          # the summary half: indexes, statistics, footer
        at = pos + 9 + rnd.randrange(max(1, n - 7))
        if at + 8 <= len(b):
            struct.pack_into("<Q", b, at, rnd.choice([2**63, 2**64 - 1, 2**32, 0, len(b) + 1]))
    elif kind == "swap":
        i, j = sorted(rnd.randrange(len(b) - 8) for _ in range(2))
        if j - i >= 8:
            b[i:i + 8], b[j:j + 8] = b[j:j + 8], b[i:i + 8]
    else:                          # a record's length field
        pos, _, _ = rnd.choice(records)
        struct.pack_into("<Q", b, pos + 1, rnd.choice([0, 1, 2**63, 2**64 - 1, rnd.randrange(1 << 20)]))
    return kind, bytes(b)


def test_mutated_mcap_files_are_read_or_refused(valid, tmp_path):
    f = bag.mcap_files(valid)[0]
    data = f.read_bytes()
    seen: dict[str, set] = {}
    changed = 0
    for case in range(180):
        rnd = random.Random(case)
        kind, mutated = mutate_mcap(data, rnd)
        d = tmp_path / f"c{case}"
        shutil.copytree(valid, d)
        (d / f.name).write_bytes(mutated)
        changed += mutated != data
        got = read_everything(d, tmp_path / f"out{case}" if case % 6 == 0 else None)
        for reader, what in got.items():
            seen.setdefault(reader, set()).add(what)
        shutil.rmtree(d)
    assert changed > 150
    # the mutations reach both outcomes of the strict readers (else they test nothing);
    # recover=True and repair refuse only a file whose magic is gone
    strict = ("read_bag", "columns", "replay")
    assert all(seen[r] == {"ok" if r != "replay" else "played", "refused"} for r in strict), str(seen)


def _library_messages(path: Path) -> tuple[list, bool]:
    """What mcap's own linear reader (``NonSeekingReader``, CRCs checked, file order)
    yields of ``path``: (topic, log time, publish time, sequence, bytes) per message, and
    whether it read the file to its end without an error."""
    out = []
    try:
        with open(path, "rb") as f:
            for _, channel, m in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
                out.append((channel.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data)))
    except Exception:  # noqa: BLE001 - the library raises many kinds on a damaged file (McapError, struct.error, ...)
        return out, False
    return out, True


def _scanned_messages(path: Path) -> tuple[list, bool]:
    """The same from the fast scanner (``scan_mcap``, recover=True), and whether it
    found no damage."""
    report = bag.ScanReport(path)
    topics, out = {}, []
    for rec in bag.scan_mcap(path, report, recover=True):
        if isinstance(rec, Channel):
            topics[rec.id] = rec.topic
        elif isinstance(rec, Message):
            out.append((topics[rec.channel_id], rec.log_time, rec.publish_time, rec.sequence, bytes(rec.data)))
    return out, report.damage is None


def test_fast_scanner_reads_what_the_mcap_library_reads(valid, tmp_path):
    """The fast path against the library's reader, on the mutated files: in file order,
    every message both yield is the same message (same topic, times, sequence, bytes),
    and when both read a file to its end, they yield the same messages."""
    f = bag.mcap_files(valid)[0]
    data = f.read_bytes()
    outcomes = {"both whole": 0, "damage found": 0}
    compared = 0
    for case in range(-1, 300):
        mutated = data if case < 0 else mutate_mcap(data, random.Random(5000 + case))[1]
        if mutated[:8] != bag.MCAP_MAGIC:
            continue                               # no MCAP file: the scanner refuses it (tested above)
        path = tmp_path / f"f{case}.mcap"
        path.write_bytes(mutated)
        theirs, their_whole = _library_messages(path)
        ours, our_whole = _scanned_messages(path)
        n = min(len(ours), len(theirs))
        assert ours[:n] == theirs[:n], case
        if our_whole and their_whole:
            assert ours == theirs, case
            outcomes["both whole"] += 1
        if not our_whole:
            outcomes["damage found"] += 1
        compared += n
        path.unlink()
    assert outcomes["both whole"] > 30 and outcomes["damage found"] > 30, outcomes
    assert compared > 30 * 3 * N_STEPS


# --------------------------------------------------------------------------- metadata.yaml

ODD_VALUES = ["abc", "-1", "1e400", "10000000000000", "[]", "{}", "null", "''", "[[[[1]]]]", "'../x.mcap'",
              "/etc/passwd", "0x7fffffffffffffff", "true", "!!binary AAAA", "2.5"]


def mutate_yaml(text: str, rnd: random.Random) -> tuple[str, bytes]:
    lines = text.splitlines()
    kind = rnd.choice(["value", "value", "value", "swap", "delete", "flip", "truncate", "indent"])
    if kind == "value":            # a scalar replaced by an odd one
        scalars = [i for i, line in enumerate(lines) if re.search(r":\s+\S", line) or line.lstrip().startswith("- ")
                   and ":" not in line]
        i = rnd.choice(scalars)
        head = re.match(r"(\s*(?:- )?[^:]*:\s+|\s*- )", lines[i]).group(1)
        lines[i] = head + rnd.choice(ODD_VALUES)
    elif kind == "swap":           # two fields' lines exchanged
        i, j = rnd.randrange(len(lines)), rnd.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "delete":
        del lines[rnd.randrange(len(lines))]
    elif kind == "indent":
        i = rnd.randrange(len(lines))
        lines[i] = "  " + lines[i] if rnd.random() < 0.5 else lines[i].lstrip()
    out = ("\n".join(lines) + "\n").encode()
    if kind == "flip":
        b = bytearray(out)
        b[rnd.randrange(len(b))] ^= rnd.randrange(1, 256)
        out = bytes(b)
    elif kind == "truncate":
        out = out[:rnd.randrange(len(out))]
    return kind, out


def test_mutated_metadata_is_read_or_refused(valid, tmp_path, monkeypatch, capsys):
    from pusupu_bag_transport import player_node as replay_node
    from pusupu_bag_transport.player import ReplayResult

    def no_play(info, *a, **k):
        return ReplayResult(0, 0, info.path, play_s=0.0)   # accepted: as far as playing (tested above)
    monkeypatch.setattr(replay_node, "play", no_play)
    text = (valid / "metadata.yaml").read_text()
    seen: dict[str, set] = {}
    refused = []
    for case in range(240):
        rnd = random.Random(1000 + case)
        kind, mutated = mutate_yaml(text, rnd)
        d = tmp_path / f"m{case}"
        shutil.copytree(valid, d)
        (d / "metadata.yaml").write_bytes(mutated)
        got = {"read_metadata": _outcome(lambda: bag.read_metadata(d)),
               "columns": _outcome(lambda: bag.read_columns(d, [_spec()], decoded=[DIAG], definitions=DEFINITIONS)),
               "open_bag": _outcome(lambda: replay.check_selection(info := replay.open_bag(d), replay.select(info)))}
        code = cli.main(["replay", str(d), "--no-progress"])
        err = capsys.readouterr().err
        assert code in (0, 2), (case, kind, err)
        if code == 2:
            assert "pusupu replay: error:" in err and str(d) in err, (case, err)
            refused.append(d)
        else:
            shutil.rmtree(d)
        got["replay_cli"] = str(code)
        for reader, what in got.items():
            seen.setdefault(reader, set()).add(what)
    assert all(len(v) == 2 for v in seen.values()), seen
    # a few as a user runs them: the same refusal, no traceback
    exe = shutil.which("pusupu") or str(Path(sys.executable).parent / "pusupu")
    for d in random.Random(7).sample(refused, 4):
        r = subprocess.run([exe, "replay", str(d), "--no-progress"], capture_output=True, text=True, timeout=120,
                           env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
        assert r.returncode == 2 and "Traceback" not in r.stderr and str(d) in r.stderr, r.stderr
