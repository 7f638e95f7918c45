"""Episode logs in MCAP: JSON messages with JSON Schemas, one file per segment.

The runner opens a segment per epoch (`open_segment(epoch)` closes the previous one), so a
kill -9 loses at most the open segment; `maple_cli.logging.salvage` reads even that one as
far as it was written. Every finished chunk is written to the file at once (no user-space
buffer), so what a killed process had finished is on disk.

`folder` is the run folder's `episodes/`: segments are `folder/segment_<epoch:05d>.mcap`.
Reopening a segment that exists (a resumed run redoing a killed epoch) overwrites it.

Channels (`<mode>` is `train` or `eval`):
- `/<mode>/call`          maple.PrimitiveCall, one per primitive call;
- `/<mode>/eef`           foxglove.PoseInFrame, the end-effector pose at every atomic step;
- `/<mode>/objects/<name>` foxglove.PoseInFrame, each task object's position per atomic step;
- `/<mode>/eef_path`      foxglove.PosesInFrame, the episode's whole end-effector path;
- `/<mode>/episode`       maple.EpisodeSummary, one per episode;
- `/metrics`              maple.Metrics, one per evaluation.

Timestamps (log_time = publish_time) are simulated nanoseconds since the run began:
`sim_time` of `log_call` is the simulated time at the call's END; its atomic steps are
stamped back from there, one control period (`control_period`) apart. Times never
decrease within a segment or across segments: a time earlier than the last one logged is
raised to it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from maple_cli.logging.schemas import schema_bytes

SEGMENT_GLOB = "segment_*.mcap"
CHUNK_SIZE = 256 * 1024

_POSE7 = (
    '{"position":{"x":%.6f,"y":%.6f,"z":%.6f},"orientation":{"x":%.6f,"y":%.6f,"z":%.6f,"w":%.6f}}'
)
_POSE3 = '{"position":{"x":%.6f,"y":%.6f,"z":%.6f},"orientation":{"x":0,"y":0,"z":0,"w":1}}'
_POSE_IN_FRAME = '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"world","pose":%s}'
_POSES_IN_FRAME = '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"world","poses":[%s]}'


def segment_name(epoch: int) -> str:
    return f"segment_{epoch:05d}.mcap"


def _plain(x: Any) -> Any:
    """json.dumps fallback for numpy scalars and arrays in `info`."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"cannot log a {type(x).__name__} in JSON")


_dumps = json.JSONEncoder(separators=(",", ":"), default=_plain).encode


class _DirectFile:
    """A file whose writes go straight to the OS: the mcap Writer writes once per finished
    chunk, so each chunk reaches the file before the next one starts (kill -9 safe).
    Not an io.RawIOBase on purpose: the Writer would wrap that in a buffer."""

    def __init__(self, path: Path):
        self._f = open(path, "wb", buffering=0)  # noqa: SIM115 - closed in close()

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = self._f.write(view)
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        os.fsync(self._f.fileno())
        self._f.close()


class EpisodeLogger:
    """Writes primitive calls, atomic-step poses, episode summaries and metrics to MCAP."""

    def __init__(self, folder: Path, *, atomic_poses: bool = True, control_period: float = 0.1):
        """`control_period`: simulated seconds per atomic step (1 / task.control_freq)."""
        self.folder = Path(folder)
        self.atomic_poses = atomic_poses
        self.epoch: int | None = None
        self._writer: Writer | None = None
        self._file: _DirectFile | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._last_ns = 0
        self._dt_ns = round(control_period * 1e9)
        # per (mode, episode): primitive names, atomic steps, pose snippets of the path
        self._open: dict[tuple[str, int], tuple[list[str], list[int], list[str]]] = {}

    # -- segments -------------------------------------------------------------------
    def open_segment(self, epoch: int) -> None:
        """Close the open segment (if any) and start `segment_<epoch>.mcap`."""
        self._close_segment()
        self.folder.mkdir(parents=True, exist_ok=True)
        self._file = _DirectFile(self.folder / segment_name(epoch))
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="maple")
        self._writer.add_metadata("maple.segment", {"epoch": str(epoch), "format": "1"})
        self._schemas = {}
        self._channels = {}
        self.epoch = epoch

    def close(self) -> None:
        """Finish the open segment: its summary, indexes and end magic."""
        self._close_segment()

    def _close_segment(self) -> None:
        if self._writer is not None and self._file is not None:
            self._writer.finish()
            self._file.close()
        self._writer = None
        self._file = None

    def __enter__(self) -> EpisodeLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state for checkpoints ------------------------------------------------------
    def state_dict(self) -> dict:
        """What a resumed run needs to keep timestamps monotonic."""
        return {"last_ns": self._last_ns}

    def load_state_dict(self, d: dict) -> None:
        self._last_ns = int(d.get("last_ns", 0))

    # -- channels -------------------------------------------------------------------
    def _channel(self, topic: str, schema: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            if self._writer is None:
                self.open_segment(0)
            assert self._writer is not None
            sid = self._schemas.get(schema)
            if sid is None:
                sid = self._writer.register_schema(schema, "jsonschema", schema_bytes(schema))
                self._schemas[schema] = sid
            cid = self._writer.register_channel(topic, "json", sid)
            self._channels[topic] = cid
        return cid

    def _ns(self, sim_time: float) -> int:
        t = max(int(round(sim_time * 1e9)), self._last_ns)
        self._last_ns = t
        return t

    def _put(self, cid: int, t: int, data: bytes) -> None:
        if self._writer is None:
            self.open_segment(0)
        self._writer.add_message(cid, t, data, t)  # type: ignore[union-attr]

    # -- messages -------------------------------------------------------------------
    def log_call(
        self,
        *,
        episode: int,
        call: int,
        mode: str,
        info: dict,
        params: list[float],
        reward: float,
        sim_time: float,
    ) -> None:
        """One primitive call: its message, then (if atomic_poses) a pose per atomic step."""
        prev_ns = self._last_ns
        t_end = self._ns(sim_time)
        n = int(info.get("atomic_steps", 0))
        world = info.get("params_world")
        dim = sum(len(v) for v in world.values()) if world is not None else len(params)
        params = np.asarray(params, dtype=float).ravel()[:dim].tolist()
        name = str(info.get("primitive", "?"))

        sketch, steps, path = self._open.setdefault((mode, episode), ([], [], []))
        sketch.append(name)
        steps.append(n)

        msg = {"episode": episode, "call": call, "mode": mode, "epoch": self.epoch}
        msg.update((k, v) for k, v in info.items() if k not in ("eef", "objects"))
        msg.update(primitive=name, params=params, reward=reward, sim_time=sim_time)
        call_cid = self._channel(f"/{mode}/call", "maple.PrimitiveCall")

        if self.atomic_poses and n > 0:
            eef = info.get("eef")
            objects = info.get("objects") or {}
            eef_rows = np.asarray(eef, dtype=float).tolist() if eef is not None else []
            obj_rows = [
                (
                    self._channel(f"/{mode}/objects/{k}", "foxglove.PoseInFrame"),
                    np.asarray(v, dtype=float).tolist(),
                )
                for k, v in objects.items()
            ]
            eef_cid = self._channel(f"/{mode}/eef", "foxglove.PoseInFrame")
            count = max(len(eef_rows), max((len(r) for _, r in obj_rows), default=0))
            dt = self._dt_ns
            for k in range(count):
                t = max(t_end - (count - 1 - k) * dt, prev_ns)
                head = (t // 1_000_000_000, t % 1_000_000_000)
                if k < len(eef_rows):
                    pose = _POSE7 % tuple(eef_rows[k][:7])
                    path.append(pose)
                    self._put(eef_cid, t, (_POSE_IN_FRAME % (*head, pose)).encode())
                for cid, rows in obj_rows:
                    if k < len(rows):
                        pose = _POSE3 % tuple(rows[k][:3])
                        self._put(cid, t, (_POSE_IN_FRAME % (*head, pose)).encode())
        self._put(call_cid, t_end, _dumps(msg).encode())

    def log_episode(self, *, episode: int, mode: str, summary: dict, sim_time: float) -> None:
        """The episode's summary (sketch and atomic steps filled in from the logged calls
        when `summary` lacks them) and its end-effector path."""
        sketch, steps, path = self._open.pop((mode, episode), ([], [], []))
        t = self._ns(sim_time)
        msg: dict[str, Any] = {"episode": episode, "mode": mode, "epoch": self.epoch}
        msg.update(summary)
        msg.setdefault("sketch", sketch)
        msg.setdefault("atomic_steps", sum(steps))
        msg.setdefault("calls", len(sketch))
        msg["sim_time"] = sim_time
        self._put(
            self._channel(f"/{mode}/episode", "maple.EpisodeSummary"), t, _dumps(msg).encode()
        )
        if path:
            data = _POSES_IN_FRAME % (t // 1_000_000_000, t % 1_000_000_000, ",".join(path))
            self._put(self._channel(f"/{mode}/eef_path", "foxglove.PosesInFrame"), t, data.encode())

    def log_metrics(self, metrics: dict, sim_time: float) -> None:
        """One evaluation's metrics (the metrics.jsonl object) on `/metrics`."""
        t = self._ns(sim_time)
        self._put(self._channel("/metrics", "maple.Metrics"), t, _dumps(metrics).encode())
