"""EpisodeLogger: files the reference mcap reader opens, messages valid against their JSON
Schemas, monotonic simulated timestamps, one file per segment."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
from mcap.reader import make_reader

from maple_cli.logging.mcap_log import EpisodeLogger
from maple_cli.logging.readers import read_calls, read_episodes

DT = 0.05


def fake_info(rng: np.random.Generator, name: str, n: int, used: int) -> dict:
    """An `info` dict shaped as the PAMDP env's (docs/contracts.md), with numpy values."""
    world = {"pos": [0.1, -0.2, 0.9]} if name == "reach" else {"action": [0.1] * 5}
    return {
        "primitive": name,
        "params_world": world,
        "atomic_steps": n,
        "steps_used": used,
        "primitive_success": np.bool_(True),
        "affordance": np.float32(0.75),
        "task_reward": 0.25,
        "task_reward_sum": 0.5 * n,
        "task_success": False,
        "task_success_any": name == "reach",
        "discard": False,
        "eef": rng.normal(size=(n, 7)),
        "objects": {"cube": rng.normal(size=(n, 3)).tolist()},
    }


def write_run(folder: Path, epochs: int = 2, episodes: int = 2, atomic_poses: bool = True):
    """Log `epochs` segments of train + eval episodes; returns what was logged per episode."""
    rng = np.random.default_rng(0)
    log = EpisodeLogger(folder, atomic_poses=atomic_poses, control_period=DT)
    steps = 0
    logged = []
    for epoch in range(epochs):
        log.open_segment(epoch)
        for mode in ("train", "eval"):
            for ep in range(episodes):
                sketch = ["reach", "atomic", "reach"]
                for call, name in enumerate(sketch):
                    n = 4 if name == "reach" else 1
                    steps += n
                    log.log_call(
                        episode=ep,
                        call=call,
                        mode=mode,
                        info=fake_info(rng, name, n, steps),
                        params=np.linspace(-1, 1, 5, dtype=np.float32),
                        reward=-0.5,
                        sim_time=steps * DT,
                    )
                log.log_episode(
                    episode=ep,
                    mode=mode,
                    summary={"return": -1.5, "task_reward": 1.0, "success": ep == 1},
                    sim_time=steps * DT,
                )
                logged.append((epoch, mode, ep, sketch))
        log.log_metrics({"epoch": epoch, "success_rate": 0.5, "atomic_steps": steps}, steps * DT)
    log.close()
    return logged


def read_all(path: Path) -> list[tuple[str, str, dict, dict, int]]:
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None, "the file must be closed with a summary"
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            assert message.publish_time == message.log_time
            out.append(
                (
                    channel.topic,
                    schema.name,
                    json.loads(message.data),
                    json.loads(schema.data),
                    message.log_time,
                )
            )
    return out


def test_round_trip_with_reference_reader(tmp_path: Path) -> None:
    write_run(tmp_path, epochs=2, episodes=2)
    files = sorted(tmp_path.glob("*.mcap"))
    assert [f.name for f in files] == ["segment_00000.mcap", "segment_00001.mcap"]

    last = 0
    validators: dict[str, jsonschema.Draft202012Validator] = {}
    for f in files:
        msgs = read_all(f)
        for topic, name, data, schema, t in msgs:
            if name not in validators:
                validators[name] = jsonschema.Draft202012Validator(schema)
            validators[name].validate(data)
            assert t >= last, f"{topic}: time went back"
            last = t
        topics = {m[0] for m in msgs}
        assert topics == {
            f"/{mode}/{t}"
            for mode in ("train", "eval")
            for t in ("call", "eef", "objects/cube", "eef_path", "episode")
        } | {"/metrics"}
        assert {m[1] for m in msgs if m[0].endswith("eef")} == {"foxglove.PoseInFrame"}

        calls = [m[2] for m in msgs if m[0] == "/train/call"]
        assert [c["primitive"] for c in calls] == ["reach", "atomic", "reach"] * 2
        reach = calls[0]
        assert reach["params"] == [-1.0, -0.5, 0.0]  # truncated to d_a = 3
        assert reach["params_world"] == {"pos": [0.1, -0.2, 0.9]}
        assert len(calls[1]["params"]) == 5
        assert reach["affordance"] == 0.75 and reach["primitive_success"] is True
        # 2 episodes x (4 + 1 + 4) atomic steps in each mode
        assert sum(m[0] == "/eval/eef" for m in msgs) == 18
        assert sum(m[0] == "/eval/objects/cube" for m in msgs) == 18
        paths = [m[2] for m in msgs if m[0] == "/eval/eef_path"]
        assert [len(p["poses"]) for p in paths] == [9, 9]
        pose = next(m[2] for m in msgs if m[0] == "/train/eef")
        assert pose["frame_id"] == "world" and set(pose["pose"]) == {"position", "orientation"}
        episodes = [m[2] for m in msgs if m[0] == "/eval/episode"]
        assert [e["success"] for e in episodes] == [False, True]
        assert episodes[0]["sketch"] == ["reach", "atomic", "reach"]  # filled from the calls
        assert episodes[0]["atomic_steps"] == 9 and episodes[0]["epoch"] == int(
            f.stem.split("_")[1]
        )


def test_atomic_steps_spaced_one_control_period(tmp_path: Path) -> None:
    write_run(tmp_path, epochs=1, episodes=1)
    msgs = read_all(tmp_path / "segment_00000.mcap")
    eef_t = [t for topic, *_, t in msgs if topic == "/train/eef"]
    # steps 1..9, one control period (DT) apart
    assert np.allclose(np.array(eef_t) / 1e9, np.arange(1, 10) * DT)
    call_t = [t for topic, *_, t in msgs if topic == "/train/call"]
    assert np.allclose(np.array(call_t) / 1e9, np.array([4, 5, 9]) * DT)


def test_no_atomic_poses(tmp_path: Path) -> None:
    write_run(tmp_path, epochs=1, episodes=1, atomic_poses=False)
    topics = {m[0] for m in read_all(tmp_path / "segment_00000.mcap")}
    assert not any("eef" in t or "objects" in t for t in topics)
    assert "/train/call" in topics and "/eval/episode" in topics


def test_readers(tmp_path: Path) -> None:
    logged = write_run(tmp_path / "episodes", epochs=2, episodes=2)
    eps = read_episodes(tmp_path)
    assert not eps.warnings
    got = [(e["epoch"], e["mode"], e["episode"], e["sketch"]) for e in eps.episodes]
    assert got == logged
    assert {e["segment"] for e in eps.episodes} == {"segment_00000.mcap", "segment_00001.mcap"}
    assert len(read_episodes(tmp_path, modes=("eval",)).episodes) == 4
    assert len(read_calls(tmp_path, modes=("train",))) == 12


def test_time_never_goes_back_and_segment_reopen(tmp_path: Path) -> None:
    log = EpisodeLogger(tmp_path)
    log.open_segment(3)
    info = {"primitive": "reach", "atomic_steps": 2, "eef": [[0] * 7] * 2}
    log.log_call(episode=0, call=0, mode="train", info=info, params=[0.0], reward=0.0, sim_time=5)
    log.log_call(episode=0, call=1, mode="train", info=info, params=[0.0], reward=0.0, sim_time=1)
    log.open_segment(3)  # a resumed run redoing epoch 3 overwrites the segment
    log.log_metrics({"epoch": 3}, sim_time=0.0)
    state = log.state_dict()
    log.close()
    times = [m[4] for m in read_all(tmp_path / "segment_00003.mcap")]
    assert times == [5_000_000_000]
    other = EpisodeLogger(tmp_path)
    other.load_state_dict(state)
    other.open_segment(4)
    other.log_metrics({"epoch": 4}, sim_time=0.0)
    other.close()
    assert [m[4] for m in read_all(tmp_path / "segment_00004.mcap")] == [5_000_000_000]


def test_params_truncated_to_the_primitive_dimension(tmp_path: Path) -> None:
    """A primitive without parameters logs none; without params_world the vector is kept."""
    log = EpisodeLogger(tmp_path)
    log.open_segment(0)
    padded = [0.5] * 7
    log.log_call(episode=0, call=0, mode="eval", info={"primitive": "release", "params_world": {},
                 "atomic_steps": 1}, params=padded, reward=0.0, sim_time=0.05)  # fmt: skip
    log.log_call(episode=0, call=1, mode="eval", info={"primitive": "x", "atomic_steps": 1},
                 params=padded, reward=0.0, sim_time=0.1)  # fmt: skip
    log.close()
    calls = [m[2] for m in read_all(tmp_path / "segment_00000.mcap") if m[0] == "/eval/call"]
    assert [c["params"] for c in calls] == [[], padded]
