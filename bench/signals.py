"""What a run's training did, evaluation by evaluation: the signals issue #14 asks to read.

    python bench/signals.py runs/search/r1/peg_insertion/maple/seed_100 [--out FILE.md]

From metrics.jsonl: success, task reward, both temperatures, both entropies against their
targets, the critic's mean Q. From the episode logs (training calls, grouped by the
evaluation window they fall in): each primitive's share of the calls, its mean affordance
score and how often it scored above 0.5, how many training episodes succeeded, and the mean
reward of the calls with reward_scale * r / (1 - gamma): what Q would be if the policy kept
earning that reward per call forever (the time-limit bootstrap's view), to hold the critic's Q mean
against (a Q far above it, with no successes, is the critic overestimating). Then, per
window, the mean and std of the atomic calls' parameters ([-1, 1], in the controller's
order: dx, dy, dz, [dyaw,] grip): where the atomic head points, which on PegInsertion
separates the seeds that find the insertion (dy < 0, toward the hole) from those that do
not (round 31). With `--stages R ...` (PegInsertion: 0.75 1.5 2.0), the atomic calls
once more, by the task reward before the call and by period: which states the head learnt
its direction from, and what each sign of one entry (`--entry`, dy) did to the reward
there (round 32); then every training and evaluation call by the stage before it, with
each primitive's share (where the greedy policy stops), and with `--outcomes release`
(Stack: `--stages 1.3 2.5 4.9`) the stages a primitive's calls ended in, and with
`--streaks R` (PegInsertion: 1.5) the runs of consecutive atomic calls after the phase that
start from task reward >= R, by length (round 52). A compact record without episode logs
gives the first table only.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from maple_cli import control
from maple_cli import run_folder as rf
from maple_cli.logging.readers import read_calls, read_episodes
from maple_cli.runner import saved_spec


def metrics_table(rows: list[dict]) -> list[str]:
    out = [
        "| epoch | atomic steps | success | reward /100 | alpha_task | alpha_param "
        "| H_task (target) | H_param (target) | Q mean |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo = r.get("losses", {})
        out.append(
            f"| {r['epoch']} | {r['atomic_steps']} | {100 * r['success_rate']:.0f}% "
            f"| {r['reward_norm']:.1f} | {r.get('alpha_task', 0):.3g} "
            f"| {r.get('alpha_param', 0):.3g} "
            f"| {lo.get('entropy_task', 0):.2f} ({lo.get('target_entropy_task', 0):.2f}) "
            f"| {lo.get('entropy_param', 0):.2f} ({lo.get('target_entropy_param', 0):.2f}) "
            f"| {lo.get('q_mean', 0):.1f} |"
        )
    return out


def windows(eval_epochs: list[int]):
    """epoch -> the evaluation epoch whose window (since the previous evaluation) holds it."""

    def window(epoch: int) -> int:
        for e in eval_epochs:
            if epoch <= e:
                return e
        return eval_epochs[-1] if eval_epochs else epoch

    return window


def kept_calls(run: Path, mode: str = "train") -> list[dict]:
    """The run's logged calls of one mode (train, eval), discarded ones left out (read
    once per run and mode)."""
    return [c for c in read_calls(run, (mode,)) if not c.get("discard")]


def training_table(
    run: Path, calls: list[dict], eval_epochs: list[int], gamma: float, scale: float
) -> list[str]:
    """Per window of epochs ending at each evaluation: primitive shares and scores."""
    episodes = read_episodes(run, ("train",)).episodes
    if not calls:
        return ["(no training calls logged)"]
    names = sorted({c["primitive"] for c in calls})
    window = windows(eval_epochs)
    by_w: dict[int, list[dict]] = defaultdict(list)
    for c in calls:
        by_w[window(int(c.get("epoch", 0)))].append(c)
    succ: dict[int, list[bool]] = defaultdict(list)
    for e in episodes:
        succ[window(int(e.get("epoch", 0)))].append(bool(e.get("success")))
    head = (
        "| up to epoch | calls | "
        + " | ".join(f"{n}: share, mean score, >0.5" for n in names)
        + " | train episodes solved | call reward (r / (1 - gamma)) |"
    )
    out = [head, "|" + "---|" * (len(names) + 4)]
    for w in sorted(by_w):
        cs = by_w[w]
        cells = []
        for n in names:
            mine = [c for c in cs if c["primitive"] == n]
            if not mine:
                cells.append("0%")
                continue
            sc = [float(c.get("affordance", 1.0)) for c in mine]
            cells.append(
                f"{100 * len(mine) / len(cs):.0f}%, {sum(sc) / len(sc):.2f}, "
                f"{100 * sum(s > 0.5 for s in sc) / len(sc):.0f}%"
            )
        s = succ.get(w, [])
        r = sum(float(c.get("reward", 0.0)) for c in cs) / len(cs)
        value = f"{scale * r / (1 - gamma):.0f}" if gamma < 1 else "-"
        out.append(
            f"| {w} | {len(cs)} | "
            + " | ".join(cells)
            + f" | {sum(s)}/{len(s)} | {r:.2f} ({value}) |"
        )
    return out


def atomic_table(calls: list[dict], eval_epochs: list[int], names: tuple[str, ...]) -> list[str]:
    """Per window: how many training calls were atomic, and their parameters' mean (std)."""
    window = windows(eval_epochs)
    by_w: dict[int, list[list[float]]] = defaultdict(list)
    for c in calls:
        if c["primitive"] == "atomic":
            by_w[window(int(c.get("epoch", 0)))].append(c["params"])
    if not by_w:
        return ["(no atomic training calls logged)"]
    out = ["| up to epoch | atomic calls | " + " | ".join(names) + " |"]
    out.append("|" + "---|" * (len(names) + 2))
    for w in sorted(by_w):
        x = np.asarray(by_w[w], dtype=float)
        cells = [f"{m:+.2f} ({sd:.2f})" for m, sd in zip(x.mean(0), x.std(0), strict=True)]
        out.append(f"| {w} | {len(x)} | " + " | ".join(cells) + " |")
    return out


def stage_labels(edges: list[float]) -> list[str]:
    """Column labels of the bins that the sorted `edges` cut the task reward into."""
    labels = [f"< {edges[0]:g}"]
    labels += [f"{a:g}-{b:g}" for a, b in zip(edges, edges[1:], strict=False)]
    return labels + [f">= {edges[-1]:g}"]


def period_of(epoch: int, phase: int) -> str:
    """The high-entropy phase, then 20 epochs at a time."""
    if epoch < phase:
        return f"0-{phase - 1} (phase)"
    a = phase + 20 * ((epoch - phase) // 20)
    return f"{a}-{a + 19}"


def stage_of(edges: list[float], reward: float) -> int:
    """The bin of a task reward among the sorted stage edges (0: below the first)."""
    return int(np.searchsorted(edges, reward, side="right"))


def by_period(keys):
    """(period, stage) keys in the order of the periods' first epochs, then of the stages."""
    return sorted(keys, key=lambda k: (int(k[0].split("-")[0]), k[1]))


def staged_calls(calls: list[dict], edges: list[float], phase: int):
    """(call, period, stage before it, task reward before it) for every call after its
    episode's first: the stage is the bin of the episode's previous call's task reward."""
    before: dict[int, float] = {}
    for c in calls:
        r0 = before.get(c["episode"])
        before[c["episode"]] = float(c["task_reward"])
        if r0 is not None:
            yield c, period_of(int(c.get("epoch", 0)), phase), stage_of(edges, r0), r0


def stage_table(
    calls: list[dict], names: tuple[str, ...], entry: str, stages: list[float], phase: int
) -> list[str]:
    """Atomic calls by the stage the task was in before them and by period: how many, the
    mean of one parameter entry, and the mean change of task reward over the call when that
    entry was below -0.3 and above +0.3. The stage is the bin of the episode's previous
    call's task reward among `stages` (PegInsertion's staged reward, x5: grasped 0.75,
    aligned ~1.5-2.0), so it says which states the atomic head learnt its direction from
    (round 32)."""
    if not any(c["primitive"] == "atomic" for c in calls):
        return ["(no atomic training calls logged)"]
    j = names.index(entry)
    edges = sorted(stages)
    labels = stage_labels(edges)
    cells: dict[str, dict[int, list[tuple[float, float]]]] = defaultdict(lambda: defaultdict(list))
    for c, p, stage, r0 in staged_calls(calls, edges, phase):
        if c["primitive"] == "atomic":
            cells[p][stage].append((float(c["params"][j]), float(c["task_reward"]) - r0))
    if not cells:
        return ["(no atomic training calls after a first call logged)"]

    def cell(xs: list[tuple[float, float]]) -> str:
        if not xs:
            return "0"
        x, dr = np.asarray(xs).T
        lo, hi = dr[x < -0.3], dr[x > 0.3]

        def part(v: np.ndarray) -> str:
            return f"{v.mean():+.3f} ({len(v)})" if len(v) else "- (0)"

        return f"{len(x)}: {x.mean():+.2f}; {part(lo)} / {part(hi)}"

    out = [
        f"atomic calls by the task reward before the call (columns) and period (rows): "
        f"n: mean {entry}; mean reward change when {entry} < -0.3 (n) / > +0.3 (n)",
        "",
        "| epochs | " + " | ".join(f"reward {lab}" for lab in labels) + " |",
        "|" + "---|" * (len(labels) + 1),
    ]
    for p in cells:  # first seen first: calls come in epoch order
        out.append(f"| {p} | " + " | ".join(cell(cells[p][i]) for i in range(len(labels))) + " |")
    return out


def choice_table(calls: list[dict], stages: list[float], phase: int, mode: str) -> list[str]:
    """What the policy chose in each stage: calls by period and by the stage before them,
    and each primitive's share of them. On the evaluation calls (deterministic policy) it
    says where the greedy policy stops: a stage it keeps choosing the same primitive in,
    never the one that leads on (Stack's hover: the cube held over its goal, not
    released)."""
    edges = sorted(stages)
    labels = stage_labels(edges)
    names = sorted({c["primitive"] for c in calls})
    rows: dict[tuple[str, int], list[str]] = defaultdict(list)
    for c, p, stage, _ in staged_calls(calls, edges, phase):
        rows[(p, stage)].append(c["primitive"])
    if not rows:
        return [f"(no {mode} calls after a first call logged)"]
    out = [
        f"{mode} calls by period and the task reward before the call: n, each primitive's share",
        "",
        "| epochs | reward before | n | " + " | ".join(names) + " |",
        "|" + "---|" * (len(names) + 3),
    ]
    for p, stage in by_period(rows):
        got = rows[(p, stage)]
        shares = [f"{100 * got.count(n) / len(got):.0f}%" for n in names]
        out.append(f"| {p} | {labels[stage]} | {len(got)} | " + " | ".join(shares) + " |")
    return out


def outcome_table(calls: list[dict], primitive: str, stages: list[float], phase: int) -> list[str]:
    """What one primitive's calls led to: by period and the stage before them, how many,
    the mean task-reward change, and the share that ended in each stage (Stack: of the
    releases made with the cube held over its goal, how many left it stacked; the value
    of releasing there against hovering on rests on that share)."""
    edges = sorted(stages)
    labels = stage_labels(edges)
    rows: dict[tuple[str, int], list[tuple[int, float]]] = defaultdict(list)
    for c, p, stage, r0 in staged_calls(calls, edges, phase):
        if c["primitive"] == primitive:
            after = stage_of(edges, float(c["task_reward"]))
            rows[(p, stage)].append((after, float(c["task_reward"]) - r0))
    if not rows:
        return [f"(no {primitive} training calls after a first call logged)"]
    out = [
        f"{primitive} calls by period and the task reward before the call: n, mean reward "
        "change, share ending in each stage",
        "",
        "| epochs | reward before | n | mean change | "
        + " | ".join(f"after {lab}" for lab in labels)
        + " |",
        "|" + "---|" * (len(labels) + 4),
    ]
    for p, stage in by_period(rows):
        got = rows[(p, stage)]
        after = [a for a, _ in got]
        shares = [f"{100 * after.count(i) / len(got):.0f}%" for i in range(len(labels))]
        change = sum(d for _, d in got) / len(got)
        out.append(
            f"| {p} | {labels[stage]} | {len(got)} | {change:+.3f} | " + " | ".join(shares) + " |"
        )
    return out


def streak_table(
    calls: list[dict], names: tuple[str, ...], entry: str, start: float, phase: int
) -> list[str]:
    """Runs of consecutive atomic training calls after the phase that start with the task
    reward at or above `start` (PegInsertion 1.5: the peg on the hole's axis), by length,
    with the median of one entry summed over the run's calls, how many summed below -2,
    and how many ended in task success. An insertion from the axis takes ~6 pushes in a
    row (round 22), so the share of runs reaching 6 says how often the policy tries it."""
    j = names.index(entry)
    lengths: list[int] = []
    sums: list[float] = []
    solved = 0
    run: list[dict] | None = None

    def close() -> None:
        nonlocal solved, run
        if run:
            lengths.append(len(run))
            sums.append(sum(float(c["params"][j]) for c in run))
            solved += any(c.get("task_success") for c in run)
        run = None

    before: dict[int, float] = {}
    episode = None
    for c in calls:
        if c["episode"] != episode:
            close()
            episode = c["episode"]
        r0 = before.get(c["episode"])
        before[c["episode"]] = float(c["task_reward"])
        if c["primitive"] != "atomic" or int(c.get("epoch", 0)) < phase:
            close()
        elif run is not None:
            run.append(c)
        elif r0 is not None and r0 >= start:
            run = [c]
    close()
    if not lengths:
        return [f"(no atomic training runs from task reward >= {start:g} after the phase)"]
    n = np.asarray(lengths)
    x = np.asarray(sums)
    counts = [int((n == k).sum()) for k in range(1, 6)] + [int((n >= 6).sum())]
    long = x[n >= 3]
    return [
        f"atomic runs after the phase from task reward >= {start:g}: how many of each length, "
        f"the summed {entry} of runs of 3 or more",
        "",
        "| runs | 1 | 2 | 3 | 4 | 5 | >= 6 (share) | median summed "
        f"{entry}, >= 3 | summed {entry} < -2 | solved |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {len(n)} | "
        + " | ".join(str(k) for k in counts[:5])
        + f" | {counts[5]} ({100 * counts[5] / len(n):.0f}%) | "
        + (
            f"{np.median(long):+.2f} | {int((long < -2).sum())} of {len(long)}"
            if len(long)
            else "- | -"
        )
        + f" | {solved} |",
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run folders")
    ap.add_argument("--out", type=Path, help="write the tables here (markdown) as well")
    ap.add_argument(
        "--stages",
        type=float,
        nargs="+",
        metavar="R",
        help="add the table of atomic calls by the task reward before the call, binned at "
        "these values (PegInsertion: 0.75 1.5 2.0)",
    )
    ap.add_argument("--entry", default="dy", help="the atomic entry --stages reads (dy)")
    ap.add_argument(
        "--streaks",
        type=float,
        metavar="R",
        help="with --stages: add the runs of consecutive atomic calls after the phase that "
        "start from task reward >= R (PegInsertion: 1.5, the peg on the axis)",
    )
    ap.add_argument(
        "--outcomes",
        nargs="+",
        default=[],
        metavar="PRIMITIVE",
        help="with --stages: what these primitives' training calls led to, by the stage "
        "before them (Stack: release; stages 1.3 2.5 4.9)",
    )
    args = ap.parse_args(argv)
    if (args.outcomes or args.streaks is not None) and not args.stages:
        print("error: --outcomes and --streaks need --stages (the task-reward edges of the "
              "stages)", file=sys.stderr)  # fmt: skip
        return 2
    text: list[str] = []
    for run in args.runs:
        path = run / "metrics.jsonl"
        if not path.is_file():
            print(f"error: {path}: no metrics.jsonl; give a run folder", file=sys.stderr)
            return 2
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        text += [f"### {run}", "", *metrics_table(rows), ""]
        spec = saved_spec(run / rf.SPEC_YAML)
        agent = spec.agent
        names = control.atomic_entries(spec.task.controller, spec.task.gripper)
        epochs = [int(r["epoch"]) for r in rows]
        calls = kept_calls(run)
        text += [*training_table(run, calls, epochs, agent.gamma, agent.reward_scale), ""]
        text += [*atomic_table(calls, epochs, names), ""]
        if args.stages:
            if args.entry not in names:
                known = ", ".join(names)
                print(f"error: --entry {args.entry}: not one of {known}", file=sys.stderr)
                return 2
            phase = agent.high_entropy.epochs
            text += [*stage_table(calls, names, args.entry, args.stages, phase), ""]
            text += [*choice_table(calls, args.stages, phase, "training"), ""]
            evals = kept_calls(run, "eval")
            text += [*choice_table(evals, args.stages, phase, "evaluation"), ""]
            for prim in args.outcomes:
                text += [*outcome_table(calls, prim, args.stages, phase), ""]
            if args.streaks is not None:
                text += [*streak_table(calls, names, args.entry, args.streaks, phase), ""]
        final = run / "final.json"
        if final.is_file():
            f = json.loads(final.read_text())
            text.append(f"final: success {f.get('success_rate')}, reward {f.get('reward_norm')}")
            text.append("")
    print("\n".join(text))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(text) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
