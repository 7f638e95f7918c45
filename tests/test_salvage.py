"""The salvage reader: the same messages as the reference reader on a good file, as much as
is there on a cut or corrupted one (with what it skipped), and a writer killed with kill -9
loses at most its open segment."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from maple_cli.logging import mcap_log
from maple_cli.logging.readers import is_closed, read_episodes
from maple_cli.logging.salvage import salvage

ROOT = Path(__file__).resolve().parents[1]


def write_segment(path: Path, episodes: int = 30, chunk: int = 8 * 1024) -> None:
    """One segment with small chunks, so that a cut file holds several whole chunks."""
    old = mcap_log.CHUNK_SIZE
    mcap_log.CHUNK_SIZE = chunk
    try:
        rng = np.random.default_rng(1)
        log = mcap_log.EpisodeLogger(path)
        log.open_segment(0)
        t = 0
        for ep in range(episodes):
            for call in range(5):
                t += 10
                info = {"primitive": "grasp", "atomic_steps": 10, "eef": rng.normal(size=(10, 7))}
                log.log_call(
                    episode=ep,
                    call=call,
                    mode="train",
                    info=info,
                    params=[0.0] * 4,
                    reward=float(call),
                    sim_time=t * 0.05,
                )
            log.log_episode(episode=ep, mode="train", summary={"success": True}, sim_time=t * 0.05)
        log.close()
    finally:
        mcap_log.CHUNK_SIZE = old


def reference(path: Path) -> list[tuple[str, int, dict]]:
    with open(path, "rb") as f:
        return [
            (c.topic, m.log_time, json.loads(m.data))
            for _, c, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def test_complete_file_matches_reference_reader(tmp_path: Path) -> None:
    write_segment(tmp_path)
    path = tmp_path / "segment_00000.mcap"
    s = salvage(path)
    assert s.complete and not s.skipped and not s.damaged
    assert [(m.topic, m.log_time, m.data) for m in s.messages] == reference(path)
    assert s.metadata["maple.segment"]["epoch"] == "0"
    only = salvage(path, topics={"/train/episode"})
    assert len(only.messages) == 30 and {m.topic for m in only.messages} == {"/train/episode"}


def test_truncated_file_reads_a_prefix(tmp_path: Path) -> None:
    write_segment(tmp_path)
    path = tmp_path / "segment_00000.mcap"
    full = reference(path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    counts = []
    for n in np.linspace(0, len(data) - 1, 25).astype(int):
        cut.write_bytes(data[:n])
        s = salvage(cut)
        assert not s.complete and s.skipped, n
        got = [(m.topic, m.log_time, m.data) for m in s.messages]
        assert got == full[: len(got)], "a cut file must give a prefix of the messages"
        counts.append(len(got))
    assert counts == sorted(counts) and counts[0] == 0
    assert counts[-1] == len(full)  # only the footer was cut: every message is there
    assert not salvage(cut).data_lost  # ...and what was skipped held no message
    assert 0 < counts[len(counts) // 2] < len(full)


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def test_corrupt_chunk_is_skipped_and_reading_goes_on(tmp_path: Path) -> None:
    write_segment(tmp_path)
    path = tmp_path / "segment_00000.mcap"
    full = reference(path)
    chunks = chunk_offsets(path)
    assert len(chunks) >= 4
    start, length = chunks[1]
    bad = bytearray(path.read_bytes())
    bad[start + length - 20] ^= 0xFF  # inside the compressed data of chunk 1
    path.write_bytes(bytes(bad))
    s = salvage(path)
    assert s.complete and s.data_lost
    assert len(s.skipped) == 1 and s.skipped[0].offset == start
    assert "chunk" in s.skipped[0].reason
    got = [(m.topic, m.log_time, m.data) for m in s.messages]
    assert 0 < len(got) < len(full)
    assert got[-1] == full[-1] and got[0] == full[0]


def test_garbage_between_records_is_skipped_by_resync(tmp_path: Path) -> None:
    write_segment(tmp_path)
    path = tmp_path / "segment_00000.mcap"
    full = reference(path)
    start, _ = chunk_offsets(path)[2]
    data = path.read_bytes()
    path.write_bytes(data[:start] + b"\xee" * 500 + b"\x06garbage" + data[start:])
    s = salvage(path)
    assert [(m.topic, m.log_time, m.data) for m in s.messages] == full
    assert any("opcode" in k.reason and k.length >= 508 for k in s.skipped)


def test_not_an_mcap_file(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"hello world" * 10)
    s = salvage(p)
    assert s.messages == [] and s.damaged and "magic" in s.skipped[0].reason
    assert "cannot read" in salvage(tmp_path / "missing.mcap").skipped[0].reason


WRITER = """
import json, os, sys, time
from pathlib import Path
from maple_cli.logging import mcap_log
mcap_log.CHUNK_SIZE = 2048
run = Path(sys.argv[1])
(run / "run.json").write_text(json.dumps({"name": "lift", "task": "Lift", "baseline": "maple",
    "seed": 0, "status": "running", "pid": os.getpid(), "epoch": 0, "total_epochs": 99}))
log = mcap_log.EpisodeLogger(run / "episodes")
t = 0
for epoch in range(1000):
    log.open_segment(epoch)
    print("open", epoch, flush=True)
    for ep in range(8):
        for call in range(3):
            t += 5
            log.log_call(episode=ep, call=call, mode="train",
                         info={"primitive": "reach", "atomic_steps": 5, "eef": [[0.1] * 7] * 5},
                         params=[0.0] * 3, reward=0.0, sim_time=t * 0.05)
        log.log_episode(episode=ep, mode="train", summary={"success": False}, sim_time=t * 0.05)
        time.sleep(0.01)
"""


def test_kill_9_loses_at_most_the_open_segment(tmp_path: Path) -> None:
    from maple_cli.report.load import load_runs

    run = tmp_path / "runs" / "lift" / "maple" / "seed_0"
    run.mkdir(parents=True)
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(run)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        for line in proc.stdout:  # type: ignore[union-attr]
            if line.strip() == "open 3":
                break
        time.sleep(0.05)  # mid-segment: some of its chunks are on disk, the rest is not
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    segments = sorted((run / "episodes").glob("*.mcap"))
    assert [p.name for p in segments][:4] == [f"segment_{i:05d}.mcap" for i in range(4)]
    for p in segments[:3]:
        assert is_closed(p) and len(reference(p)) == 8 * (
            3 + 15 + 1 + 1
        )  # calls, poses, summary, path
    assert not is_closed(segments[3])

    eps = read_episodes(run)
    per_segment = [sum(e["segment"] == p.name for e in eps.episodes) for p in segments]
    assert per_segment[:3] == [8, 8, 8]
    assert len(eps.warnings) == 1 and "not closed" in eps.warnings[0]

    runs, _ = load_runs(tmp_path / "runs")
    assert len(runs) == 1
    issues = " ".join(runs[0].issues)
    assert "killed" in issues and "segment_00003.mcap" in issues
