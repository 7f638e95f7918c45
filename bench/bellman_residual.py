"""Does the critic hold its own Bellman equation, on its replay data and along the greedy
policy's episodes? (issue #14)

    python bench/bellman_residual.py RUN [--newest 30000] [--seeds 500 501 ...] [--draws 8]
        [--out FILE] [--json]

The residual of a call is Q(s, a, x) - y, with y the critic's own regression target
(SACAgent.critic_target: r + gamma V(s'), V from a' ~ pi_t(.|s') and x' from its head,
scored by the target critics), averaged over `--draws` draws of a' and x'. On the replay
data (the checkpoint's newest transitions, the calls the critic is fitted to) its median
sits near 0, a little below while Q is still rising. Along the deterministic episodes from
reset states (the given seeds; the default 500-519 is not among the evaluation seeds) the
calls are the greedy pick at each state: where the critic's ranking of the primitives is
within its own error, the pick is the primitive whose Q is most over its target (the
winner's curse of an argmax over noisy values), and the residuals there sit above the
data's. Given per primitive, for the episodes' first calls, and for the rest.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from probe_agent import has_checkpoint, newest, opened_run, play_greedy, reset_state_parser

from maple_cli.agents.buffer import ReplayBuffer


def residuals(agent, batch: dict[str, torch.Tensor], draws: int) -> np.ndarray:
    """Q(s, a, x) - mean over `draws` of the critic's target y, per row (twin critics' min)."""
    with torch.no_grad():
        q = agent.critic(batch["obs"], batch["action"], batch["params"]).min(0).values
        n = len(q)
        y = sum(agent.critic_target(batch, agent.draw_noise(n)) for _ in range(draws)) / draws
    return (q - y).numpy()


def replay_batch(state: dict, max_calls: int, n: int) -> dict[str, torch.Tensor]:
    """The checkpoint's newest `n` transitions as a batch."""
    buf = state["buffer"]
    rb = ReplayBuffer(int(buf["capacity"]), buf["obs"].shape[1], buf["params"].shape[1], max_calls)
    rb.load_state_dict(buf)
    return rb.rows(newest(state, n)[0])


def greedy_batch(episodes: dict[int, list[dict]]) -> dict[str, torch.Tensor]:
    """Every call of the greedy episodes (`play_greedy` with `greedy_row`) that the episode
    went on after (so that s' is the next call's state), as a batch."""
    cols: dict[str, list] = {k: [] for k in ("obs", "action", "params", "reward", "next_obs")}
    cols.update(call_index=[], next_call_index=[], done=[])
    for ep in episodes.values():
        for t, (c, nxt) in enumerate(zip(ep, ep[1:], strict=False)):
            cols["obs"].append(c["obs"])
            cols["action"].append(c["a"])
            cols["params"].append(c["x"])
            cols["reward"].append(c["reward"])
            cols["next_obs"].append(nxt["obs"])
            cols["call_index"].append(t)
            cols["next_call_index"].append(t + 1)
            cols["done"].append(0.0)
    ints = ("action", "call_index", "next_call_index")
    return {
        k: torch.as_tensor(np.asarray(v), dtype=torch.int64 if k in ints else torch.float32)
        for k, v in cols.items()
    }


def greedy_row(env, agent, obs, a, x) -> dict:
    """What `greedy_batch` needs of each greedy call: its state, primitive and parameters."""
    return {"obs": obs, "a": int(a), "x": np.asarray(x, np.float32)}


def grouped(names: list[str], batch: dict[str, torch.Tensor], res: np.ndarray) -> dict:
    """Median, quartiles and count per primitive, split into first calls and the rest."""
    a, first = batch["action"].numpy(), batch["call_index"].numpy() == 0
    out: dict = {"all": _stats(res)}
    for k, name in enumerate(names):
        for label, m in (("first call", first), ("later calls", ~first)):
            sel = (a == k) & m
            if sel.any():
                out[f"{name}, {label}"] = _stats(res[sel])
    return out


def _stats(v: np.ndarray) -> dict:
    lo, mid, hi = np.percentile(v, [25, 50, 75])
    return {"n": int(len(v)), "median": float(mid), "q25": float(lo), "q75": float(hi)}


def measure(folder: Path, n: int, seeds: list[int], draws: int) -> dict:
    with opened_run(folder) as (spec, env, agent, state):  # read and built once for both parts
        episodes = play_greedy(env, agent, spec.agent.max_calls, seeds, greedy_row)
    names = list(spec.library.names)
    data = replay_batch(state, spec.agent.max_calls, n)
    greedy = greedy_batch(episodes)
    return {
        "run": str(folder),
        "replay": grouped(names, data, residuals(agent, data, draws)),
        "greedy": grouped(names, greedy, residuals(agent, greedy, draws)),
    }


def render(m: dict) -> str:
    out = [f"### {m['run']}: Q - y (the critic's own target)\n"]
    out.append("| calls | replay: n | median | quartiles | greedy: n | median | quartiles |")
    out.append("|---|---|---|---|---|---|---|")
    for key in dict.fromkeys([*m["replay"], *m["greedy"]]):
        cells = []
        for part in ("replay", "greedy"):
            s = m[part].get(key)
            cells += (
                [str(s["n"]), f"{s['median']:.2f}", f"{s['q25']:.2f} .. {s['q75']:.2f}"]
                if s
                else ["0", "", ""]
            )
        out.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = reset_state_parser(__doc__)
    ap.add_argument("--newest", type=int, default=30000, help="replay transitions read")
    ap.add_argument("--draws", type=int, default=8, help="target draws averaged per call")
    ap.add_argument("--out", type=Path, help="write the table here (markdown) as well")
    ap.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not has_checkpoint(args.run):
        return 2
    m = measure(args.run, args.newest, args.seeds, args.draws)
    text = json.dumps(m, indent=1) if args.json else render(m)
    print(text)
    if args.out:
        args.out.write_text(render(m))
    return 0


if __name__ == "__main__":
    sys.exit(main())
