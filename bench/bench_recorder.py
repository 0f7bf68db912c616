"""The recorder's per-message cost: ``BagWriter.write`` throughput for ~600-byte messages.

    ./with-venv python bench/bench_recorder.py [--n 100000] [--repeat 7] [--base REV]

Writes ``--n`` messages (604 bytes each: a CDR encapsulation, a stamp and 74 float64 of
slowly varying signals, so zstd sees data like the lockstep topics') round-robin on
three topics into a new bag with the recorder's defaults (zstd, 768 KiB chunks, 1 s
flush period), timing the ``write`` calls (chunk compression and the rolling summary
included) and then ``close``. Prints messages/s and us per message, the median over
``--repeat`` runs, by wall time and by this process's CPU time (less moved by the
other loads of a shared machine). With ``--base REV`` the ``writer.py`` of that git revision is
loaded too and the two run alternately (base, new, base, new, ...), so a busy shared
machine slows both alike; it prints the ratio new/base of the medians and the median of
the per-pair ratios. Then the same for the MCAP writer's ``add_message`` alone (CPU),
and, in the same rounds, for the mcap library's public ``mcap.writer.Writer`` on the
same messages (its ``add_message`` into a file, chunks compressed alike, the summary
only at ``finish``): what the recorder would pay per message on the public API.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from pusupu_bag.definitions import message_definition

REPO = Path(__file__).resolve().parents[1]
RECORDER = "src/pusupu_bag/pusupu_bag/writer.py"
CHUNK_SIZE_BYTES = 768 * 1024
TOPICS = ("/joint_states", "/slider_reference", "/pmac/state")
N_FLOATS = 74


def _payloads(k: int) -> list[bytes]:
    """``k`` distinct messages; the timed loop cycles through them."""
    out = []
    for i in range(k):
        sec, nsec = divmod(i * 1_000_000, 1_000_000_000)
        values = [math.sin(0.001 * i + 0.1 * j) for j in range(N_FLOATS)]
        out.append(b"\x00\x01\x00\x00" + struct.pack(f"<iI{N_FLOATS}d", sec, nsec, *values))
    return out


def load_module(path: Path, name: str):
    """The Python file ``path`` imported as module ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module            # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def module_at(rev: str, rel_path: str, folder: Path, name: str):
    """The repository file ``rel_path`` as it was at git revision ``rev``, imported as
    module ``name`` (written into ``folder`` first), for a back-to-back comparison."""
    src = subprocess.run(["git", "show", f"{rev}:{rel_path}"], cwd=REPO, check=True,
                         capture_output=True, text=True).stdout
    (folder / f"{name}.py").write_text(src)
    return load_module(folder / f"{name}.py", name)


def run_once(recorder, n: int, payloads: list[bytes], root: Path, tag: str) -> tuple[float, float, float]:
    """(write loop wall time [s], its CPU time [s], close [s]) for ``n`` messages into a
    new bag under ``root``."""
    d = root / tag
    w = recorder.BagWriter(d)
    for t in TOPICS:
        w.add_topic(t, "sensor_msgs/msg/JointState")
    write, k = w.write, len(payloads)
    c0, t0 = time.process_time(), time.perf_counter()
    for i in range(n):
        write(TOPICS[i % 3], payloads[i % k], i * 333_333)
    t1, c1 = time.perf_counter(), time.process_time()
    w.close()
    t2 = time.perf_counter()
    for p in d.iterdir():
        p.unlink()
    d.rmdir()
    return t1 - t0, c1 - c0, t2 - t1


def run_writer_once(recorder, n: int, payloads: list[bytes], root: Path, tag: str) -> float:
    """CPU time [s] of the MCAP writer's own ``add_message`` for ``n`` messages (chunks
    written to the file with their trailers as BagWriter writes them), without
    BagWriter's checks and bookkeeping: the part this writer and the base differ in."""
    d = root / tag
    w = recorder.BagWriter(d)
    ids = [w.add_topic(t, "sensor_msgs/msg/JointState").channel_id for t in TOPICS]
    k = len(payloads)
    if hasattr(recorder, "_FastWriter"):
        # a --base revision from before the own writer (mcap-Writer-based, BagWriter commits):
        # that frozen revision has no public name for its writer, so only its internals reach it
        add, stream, commit = w._writer.add_message, w._stream, w._commit
        c0 = time.process_time()
        for i in range(n):
            add(ids[i % 3], i * 333_333, payloads[i % k], i * 333_333, i)
            if stream.pending:
                commit()
    else:                                        # the own writer: commits itself
        # (a --base revision of it from before BagWriter.mcap_writer: the same object, unnamed)
        writer = w.mcap_writer if hasattr(type(w), "mcap_writer") else w._writer
        add = writer.add_message
        c0 = time.process_time()
        for i in range(n):
            add(ids[i % 3], i * 333_333, payloads[i % k], i * 333_333, i)
    c1 = time.process_time()
    w.close()
    for p in d.iterdir():
        p.unlink()
    d.rmdir()
    return c1 - c0


def run_library_writer_once(n: int, payloads: list[bytes], root: Path, tag: str) -> float:
    """CPU time [s] of the mcap library's public ``Writer.add_message`` for ``n``
    messages on the three topics (schema and channels registered as BagWriter does, zstd,
    768 KiB chunks, written to a file), ``finish`` not included."""
    path = root / f"{tag}.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        schema = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                                   message_definition("sensor_msgs/msg/JointState").encode())
        ids = [w.register_channel(t, "cdr", schema, {}) for t in TOPICS]
        add, k = w.add_message, len(payloads)
        c0 = time.process_time()
        for i in range(n):
            add(ids[i % 3], i * 333_333, payloads[i % k], i * 333_333, i)
        c1 = time.process_time()
        w.finish()
    path.unlink()
    return c1 - c0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000, help="messages per run")
    ap.add_argument("--repeat", type=int, default=7, help="runs per writer")
    ap.add_argument("--base", default=None, help="git revision whose writer.py to compare with")
    args = ap.parse_args(argv)

    payloads = _payloads(5000)
    size = len(payloads[0])
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        root = Path(tmp)
        writers = {}
        if args.base:
            writers["base"] = module_at(args.base, RECORDER, root, "recorder_base")
        writers["new"] = load_module(REPO / RECORDER, "recorder_new")
        times: dict[str, list[tuple[float, float, float]]] = {k: [] for k in writers}
        writer_cpu: dict[str, list[float]] = {k: [] for k in writers}
        library_cpu: list[float] = []
        run_once(writers["new"], min(args.n, 10_000), payloads, root, "warmup")
        for r in range(args.repeat):
            for name, module in writers.items():
                times[name].append(run_once(module, args.n, payloads, root, f"{name}{r}"))
                writer_cpu[name].append(run_writer_once(module, args.n, payloads, root, f"{name}w{r}"))
            library_cpu.append(run_library_writer_once(args.n, payloads, root, f"library{r}"))

    print(f"BagWriter.write, {args.n} messages of {size} bytes on {len(TOPICS)} topics, zstd, "
          f"768 KiB chunks, 1 s flush; median of {args.repeat} runs"
          + (" (alternating base, new)" if args.base else ""))
    rates: dict[tuple[str, str], list[float]] = {}
    for clock, col in (("wall", 0), ("CPU", 1)):
        for name, runs in times.items():
            rate = rates[clock, name] = [args.n / r[col] for r in runs]
            med = statistics.median(rate)
            print(f"  {name:4s} {clock:4s}: {med:9.0f} messages/s  ({1e6 / med:.2f} us per message; "
                  f"runs {min(rate):.0f}-{max(rate):.0f}/s)")
        if args.base:
            ratio_of_medians = statistics.median(rates[clock, "new"]) / statistics.median(rates[clock, "base"])
            pairs = [a / b for a, b in zip(rates[clock, "new"], rates[clock, "base"])]
            print(f"  new/base {clock}: {ratio_of_medians:.2f} (ratio of medians), "
                  f"{statistics.median(pairs):.2f} (median of per-pair ratios, {min(pairs):.2f}-{max(pairs):.2f})")
    print("MCAP writer's add_message alone (chunks and trailers included), CPU time:")
    for name, runs in writer_cpu.items():
        rate = [args.n / c for c in runs]
        med = statistics.median(rate)
        print(f"  {name:4s}: {med:9.0f} messages/s  ({1e6 / med:.2f} us per message; runs {min(rate):.0f}-{max(rate):.0f}/s)")
    if args.base:
        pairs = [b / a for a, b in zip(writer_cpu["new"], writer_cpu["base"])]
        print(f"  new/base: {statistics.median(writer_cpu['base']) / statistics.median(writer_cpu['new']):.2f} "
              f"(ratio of medians), {statistics.median(pairs):.2f} (median of per-pair ratios, "
              f"{min(pairs):.2f}-{max(pairs):.2f})")
    rate = [args.n / c for c in library_cpu]
    med = statistics.median(rate)
    print(f"  mcap.writer.Writer.add_message (the library's public writer): {med:9.0f} messages/s  "
          f"({1e6 / med:.2f} us per message; runs {min(rate):.0f}-{max(rate):.0f}/s); new/library "
          f"{statistics.median(library_cpu) / statistics.median(writer_cpu['new']):.2f} (ratio of medians), "
          f"{statistics.median(b / a for a, b in zip(writer_cpu['new'], library_cpu)):.2f} (median of per-round ratios)")
    for name, runs in times.items():
        print(f"  {name:4s} BagWriter.close: {statistics.median(r[2] for r in runs) * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
