"""What the task policy sees, per primitive, at a run's last checkpoint (issue #14, item 1).

    python bench/probe_agent.py runs/search/r1/peg_insertion/maple/seed_100 [--n 4096]

The task policy is trained on, per primitive k, the soft value
    Q(s, k, x_k) - alpha_p log pi_p(x_k | s, k)        (x_k ~ head k)
(and its own entropy term). This prints, over the newest `--n` transitions of the replay
buffer (the states the policy is trained on now): pi_t(k|s), Q(s, k, x_k), the head's entropy
H_k = -E log pi_p(x_k), the bonus alpha_p H_k, their sum, and the mean stored reward of the
calls that used k. Heads with few used dimensions (release: none) get the largest H_k, since
nothing in Q shapes their padded dimensions; the bonus column shows what that is worth.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from maple_cli import run_folder as rf
from maple_cli.agents import make_agent
from maple_cli.agents.networks import tanh_gaussian
from maple_cli.agents.sketch import SketchWalk
from maple_cli.envs.factory import build_env
from maple_cli.runner import saved_spec


def load_agent(folder: Path, env=None, spec=None):
    """(spec, agent, checkpoint state) of a run folder's last checkpoint, on the CPU. The
    agent gets the library's own parameter sizes (agent.mask_unused_params reads them):
    from `env`, the run's task already built, or from one built and closed here. `spec`:
    the run's saved spec when the caller has read it already."""
    spec = spec if spec is not None else saved_spec(folder / rf.SPEC_YAML)
    state = rf.load_checkpoint(folder)
    if state is None:
        raise SystemExit(f"error: {folder}: no checkpoint; give a run folder with checkpoints/")
    meta = state["agent"]["meta"]
    if env is None:
        env = build_env(spec)
        dims = list(env.param_dims)
        env.close()
    else:
        dims = list(env.param_dims)
    agent = make_agent(
        meta["obs_dim"],
        dims,
        spec.agent,
        device=torch.device("cpu"),
        seed=0,
        reward_max=spec.task.reward_scale,
    )
    agent.load_state_dict(state["agent"])
    return spec, agent, state


def newest(state: dict, n: int) -> tuple[np.ndarray, torch.Tensor]:
    """Buffer indices of a checkpoint's newest `n` transitions (newest first) and their
    observations: the states the policy is being trained on now."""
    buf = state["buffer"]
    size, ptr = int(buf["size"]), int(buf["ptr"])
    idx = (ptr - 1 - np.arange(min(n, size))) % max(size, 1)
    return idx, torch.as_tensor(np.asarray(buf["obs"])[idx], dtype=torch.float32)


def greedy_q(agent, obs: torch.Tensor, mean: torch.Tensor) -> torch.Tensor:
    """Q(s, k, tanh mean_k) per primitive, [k, B]: the min of the twin critics at each head's
    greedy parameters (`mean` from the heads' pre-tanh means, [heads, B, d])."""
    return agent.critic.all_primitives(obs, torch.tanh(mean), frozen=True).min(0).values


def greedy_q_at(agent, obs: np.ndarray) -> list[float]:
    """Q(s, k, tanh mean_k) per primitive at one observation: what the critic promises for
    each primitive called with its head's greedy parameters."""
    o = torch.as_tensor(obs, dtype=torch.float32)[None]
    with torch.no_grad():
        mean, _ = agent._mean_log_std(agent.heads(o))
        return greedy_q(agent, o, mean)[:, 0].tolist()


def greedy_episodes(
    folder: Path,
    env_name: str,
    seeds: list[int],
    row: Callable[..., dict],
    override: Callable[..., tuple] | None = None,
) -> dict[int, list[dict]]:
    """One deterministic episode of a run's last checkpoint per seed, one row per call:
    primitive, used parameters, reward and task success, plus what `row(env, agent, obs, a,
    x)` returns after the call (`obs`: the state the call started from). `override(env,
    obs, call, a, x) -> (a, x)` may replace the policy's call before it is made. A run with a
    fixed sketch (`--sketch`) walks it, as its evaluation episodes do. The checkpoint is read
    and the task built once for all seeds; a run of another task is refused."""
    with opened_run(folder, env_name) as (spec, env, agent, _):
        walk = SketchWalk(spec.agent.sketch, env.names) if spec.agent.sketch.primitives else None
        return play_greedy(env, agent, spec.agent.max_calls, seeds, row, override, walk)


@contextmanager
def opened_run(folder: Path, env_name: str | None = None) -> Iterator[tuple]:
    """(spec, task, agent, checkpoint state) of a run folder's last checkpoint, the task
    built once and closed on leaving; with `env_name`, a run of another task is refused."""
    spec = saved_spec(folder / rf.SPEC_YAML)
    if env_name is not None and spec.task.env != env_name:
        raise SystemExit(f"error: {folder}: a {spec.task.env} run; this probe is {env_name}'s")
    env = build_env(spec)
    try:
        spec, agent, state = load_agent(folder, env, spec)
        yield spec, env, agent, state
    finally:
        env.close()


def play_greedy(
    env,
    agent,
    max_calls: int,
    seeds: list[int],
    row: Callable[..., dict],
    override: Callable[..., tuple] | None = None,
    walk: SketchWalk | None = None,
) -> dict[int, list[dict]]:
    """The episodes of `greedy_episodes` with a task and an agent already at hand; with
    `walk`, the fixed sketch chooses each primitive and its end ends the episode (the
    runner's rule)."""
    out: dict[int, list[dict]] = {}
    for seed in seeds:
        rows = out[seed] = []
        obs = env.reset(seed)
        if walk is not None:
            walk.reset()
        for call in range(max_calls):
            forced = walk.current() if walk is not None else None
            a, x = agent.act(obs, call, deterministic=True, primitive=forced)
            if override is not None:
                a, x = override(env, obs, call, a, x)
            before = obs
            obs, r, done, info = env.step(a, x)
            rows.append(
                {
                    "primitive": env.names[a],
                    "params": [round(float(v), 2) for v in x[: env.param_dims[a]]],
                    "reward": float(r),
                    "affordance": float(info["affordance"]),
                    **row(env, agent, before, a, x),
                    "success": env.task_success(),
                }
            )
            if done or info.get("discard"):
                break
            if walk is not None:
                walk.advance(float(info["affordance"]))
                if walk.current() is None:
                    break
    return out


RESET_SEEDS = list(range(500, 520))
"""Reset states for the greedy-episode probes: not among the evaluation seeds."""


def reset_state_parser(doc: str) -> argparse.ArgumentParser:
    """The shared command line of the probes that read a checkpoint from reset states:
    RUN and --seeds (default RESET_SEEDS)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=RESET_SEEDS)
    return ap


def trace_parser(doc: str) -> argparse.ArgumentParser:
    """The shared command line of the call-by-call trace probes (bench/door_latch.py,
    bench/cleanup_legs.py): RUN, --seeds (default 7) and --every."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7])
    ap.add_argument("--every", type=int, default=1, help="print every N-th call (and the last)")
    return ap


def call_table(rows: list[dict], columns: dict[str, Callable[[dict], str]], every: int = 1) -> str:
    """A greedy episode's rows (`greedy_episodes`) as a markdown table: call, primitive,
    params, reward, then one column per `columns` entry (header: cell of a row); every
    `every`-th call and the last."""
    head = ["call", "primitive", "params", "reward", *columns]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for i in sorted(set(range(0, len(rows), max(every, 1))) | {len(rows) - 1}):
        r = rows[i]
        cells = [str(i), r["primitive"], str(r["params"]), f"{r['reward']:.2f}"]
        lines.append("| " + " | ".join(cells + [cell(r) for cell in columns.values()]) + " |")
    return "\n".join(lines)


def emit(text: str, out: Path | None) -> int:
    """Print a probe's markdown and write it to `out` as well, if given; exit status 0."""
    print(text)
    if out:
        out.write_text(text)
    return 0


def has_checkpoint(run: Path) -> bool:
    """True if `run` holds a checkpoint; else says so on stderr (the caller exits 2)."""
    if (run / rf.CHECKPOINT).is_file():
        return True
    print(f"error: {run}: no {rf.CHECKPOINT}; give a run folder with its checkpoint",
          file=sys.stderr)  # fmt: skip
    return False


def probe(folder: Path, n: int, samples: int = 8) -> dict:
    spec, agent, state = load_agent(folder)
    k = agent.k
    buf = state["buffer"]
    idx, obs = newest(state, n)
    actions = np.asarray(buf["action"])[idx]
    rewards = np.asarray(buf["reward"])[idx]
    call = torch.as_tensor(np.asarray(buf["call_index"])[idx].astype(np.int64))
    alpha_p = float(agent.log_alpha_param.detach().exp())
    alpha_t = float(agent.log_alpha_task.detach().exp())
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        pi, z, past = torch.ones(len(idx), 1), None, None
        if agent.task is not None:  # the raw logits; the clamp passes those it cuts no gradient
            z = agent._task_logits(obs, call)
            logp, past = agent._task_logp(obs, call, z)
            pi, past = logp.exp(), past.float()
        mean, log_std = agent._mean_log_std(agent.heads(obs))  # [heads, B, d]
        mask = None if agent.lp_mask is None else agent.lp_mask.unsqueeze(1)
        qs, hs = [], []
        for _ in range(samples):
            eps = torch.randn(mean.shape, generator=gen)
            x, lp = tanh_gaussian(mean, log_std, eps, mask)
            qs.append(agent.critic.all_primitives(obs, x, frozen=True).min(0).values)
            hs.append(-lp)
        q = torch.stack(qs).mean(0)  # [k, B]
        h = torch.stack(hs).mean(0)
        q_det = greedy_q(agent, obs, mean)
    rows = []
    for a in range(k):
        mine = actions == a
        rows.append({
            "k": a,
            "pi_t": float(pi[:, a].mean()),
            "logit": None if z is None else float(z[:, a].mean()),
            "beyond_clamp": None if past is None else float(past[:, a].mean()),
            "q": float(q[a].mean()),
            "q_det": float(q_det[a].mean()),
            "head_entropy": float(h[a].mean()),
            "bonus": alpha_p * float(h[a].mean()),
            "soft": float((q[a] + alpha_p * h[a]).mean()),
            "stored_share": float(mine.mean()),
            "stored_reward": float(rewards[mine].mean()) if mine.any() else None,
            # the head's pre-tanh noise per parameter dimension, median over the states
            "std": log_std[min(a, len(log_std) - 1)].exp().median(0).values.tolist(),
        })  # fmt: skip
    return {
        "run": str(folder),
        "epoch": state.get("counters", {}).get("epoch"),
        "alpha_task": alpha_t,
        "alpha_param": alpha_p,
        "transitions": len(idx),
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--n", type=int, default=4096, help="newest transitions probed")
    ap.add_argument("--names", default="", help="primitive names, comma-separated, in order")
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    out = probe(args.run, args.n)
    names = args.names.split(",") if args.names else None
    if names is None:
        names = list(saved_spec(args.run / rf.SPEC_YAML).library.names)
    print(
        f"{out['run']}: alpha_task {out['alpha_task']:.3g}, "
        f"alpha_param {out['alpha_param']:.3g}, {out['transitions']} newest transitions"
    )
    print(
        "| primitive | pi_t | Q(s,k,x~head) | Q(s,k,tanh mean) | head entropy | alpha_p H | "
        "Q + alpha_p H | share stored | mean stored reward |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in out["rows"]:
        sr = "-" if r["stored_reward"] is None else f"{r['stored_reward']:.2f}"
        print(
            f"| {names[r['k']]} | {r['pi_t']:.2f} | {r['q']:.1f} | {r['q_det']:.1f} | "
            f"{r['head_entropy']:.1f} | {r['bonus']:.2f} | {r['soft']:.1f} | "
            f"{100 * r['stored_share']:.0f}% | {sr} |"
        )
    if out["rows"][0]["logit"] is not None:
        print(
            "\nRaw task logits (mean; share of states past the clamp, which passes no gradient): "
            + ", ".join(
                f"{names[r['k']]} {r['logit']:.1f} ({100 * r['beyond_clamp']:.0f}%)"
                for r in out["rows"]
            )
        )
    print("\nPre-tanh noise per parameter dimension (median over the states; padding included):")
    for r in out["rows"]:
        print(f"- {names[r['k']]}: {', '.join(f'{v:.3f}' for v in r['std'])}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
