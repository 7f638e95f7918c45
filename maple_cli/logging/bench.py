"""Cost of logging: `python -m maple_cli.logging.bench` logs synthetic episodes shaped like
Lift's (150 atomic steps, 15-step calls, end-effector pose and two objects per step) and
prints microseconds and bytes per logged atomic step."""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from maple_cli.logging.mcap_log import EpisodeLogger


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--objects", type=int, default=2)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    steps_per_call, calls = 15, 10
    infos = [
        {
            "primitive": "reach",
            "params_world": {"pos": [0.1, 0.2, 0.9]},
            "atomic_steps": steps_per_call,
            "steps_used": (c + 1) * steps_per_call,
            "primitive_success": True,
            "affordance": 0.8,
            "task_reward": 0.1,
            "task_reward_sum": 1.0,
            "task_success": False,
            "task_success_any": False,
            "discard": False,
            "eef": rng.normal(size=(steps_per_call, 7)),
            "objects": {
                f"obj{k}": rng.normal(size=(steps_per_call, 3)) for k in range(args.objects)
            },
        }  # fmt: skip
        for c in range(calls)
    ]
    params = np.zeros(5, np.float32)
    with tempfile.TemporaryDirectory() as d:
        log = EpisodeLogger(Path(d))
        log.open_segment(0)
        steps = 0
        t0 = time.perf_counter()
        for ep in range(args.episodes):
            for c, info in enumerate(infos):
                steps += steps_per_call
                log.log_call(episode=ep, call=c, mode="train", info=info, params=params,
                             reward=0.0, sim_time=steps * 0.05)  # fmt: skip
            log.log_episode(episode=ep, mode="train", summary={"success": False},
                            sim_time=steps * 0.05)  # fmt: skip
        log.close()
        dt = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in Path(d).iterdir())
    print(f"{steps} atomic steps ({args.objects} objects): {dt / steps * 1e6:.1f} us and "
          f"{size / steps:.0f} bytes per logged atomic step")  # fmt: skip


if __name__ == "__main__":
    main()
