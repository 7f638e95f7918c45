"""Where a policy lets go: a primitive's calls by how far apart two named points were.

    python bench/release_offset.py runs/search/r35_original/stack/maple/seed_100 cubeA cubeB \
        --stage 2.5 4.9 [--primitive release] [--out FILE.md]

From the run's logged object points (`logging.atomic_poses`, on by default): for every
kept call (training and evaluation) the horizontal distance between points A and B
(`maple_points()` names: Stack cubeA cubeB, NutAssemblyRound round_nut round_peg,
PickPlaceCan can can_target) and A's height above B where the call began, that is at the
end of the episode's previous call; an episode's first call starts from the reset, which
is not logged, and is left out. With
`--stage LO HI` only the calls made with the task reward before the call in [LO, HI)
(Stack: 2.5 4.9, cube A lifted, not stacked). Two tables: the primitive's calls (release)
by that distance, with the share after which the task was solved (the task's own success
test) and the median height: how close the points must be for the call to pay; then per
period of epochs and mode, where the calls at the stage were made (distance quartiles) and
the primitive's share of them: where the policy holds, and whether it lets go there
(issue #14's Stack cell: the greedy hover sits off cube B, where a release drops the cube).
With `--aim reach`, a third: where that primitive's position parameter aimed from B.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from maple_cli import run_folder as rf
from maple_cli.logging.readers import MODES, iter_messages
from maple_cli.runner import saved_spec

BINS_MM = (0, 10, 20, 30, 50, 80, 120)


def call_offsets(run: Path, a: str, b: str) -> list[dict]:
    """One row per kept call that is not an episode's first: mode, epoch, primitive, the
    task reward before and after it, solved after it, the points' horizontal distance (m)
    and A's height above B at its start, and `aim`: where the call's position parameter
    (`params_world["pos"]`, if it has one) lay from B then (m, xyz; else None)."""
    topics = {f"/{m}/{t}" for m in MODES for t in ("call", f"objects/{a}", f"objects/{b}")}
    last: dict[tuple, dict] = {}  # (mode, episode) -> the previous call's end
    seen: dict[str, dict[str, list[float]]] = {m: {} for m in MODES}  # since the last call
    names: set[str] = set()
    rows = []
    for _, m in iter_messages(run, topics):
        mode, _, kind = m.topic[1:].partition("/")
        if kind != "call":
            p, name = m.data["pose"]["position"], kind.rpartition("/")[2]
            seen[mode][name] = [p["x"], p["y"], p["z"]]
            names.add(name)
            continue
        c = m.data
        key = (mode, c["epoch"], c["episode"]) if mode == "eval" else (mode, c["episode"])
        prev = last.get(key) if c["call"] > 0 else None
        end = {**(prev or {}).get("points", {}), **seen[mode]}
        seen[mode] = {}
        last[key] = {"points": end, "reward": c["task_reward"]}
        if prev is None or c.get("discard") or not {a, b} <= prev["points"].keys():
            continue
        pa, pb = np.array(prev["points"][a]), np.array(prev["points"][b])
        pos = (c.get("params_world") or {}).get("pos")
        rows.append(
            {
                "mode": mode,
                "epoch": int(c["epoch"]),
                "primitive": c["primitive"],
                "before": prev["reward"],
                "after": c["task_reward"],
                "solved": bool(c["task_success"]),
                "offset": float(np.linalg.norm((pa - pb)[:2])),
                "height": float(pa[2] - pb[2]),
                "aim": None if pos is None else (np.asarray(pos, float) - pb).tolist(),
            }
        )
    missing = sorted({a, b} - names)
    if missing:
        raise LookupError(
            f"{run}: no point {', '.join(missing)} logged (give names of the task's "
            "maple_points(), e.g. Stack's cubeA cubeB; runs log them with "
            "logging.atomic_poses true)"
        )
    return rows


def at_stage(rows: list[dict], stage: tuple[float, float] | None) -> list[dict]:
    if stage is None:
        return rows
    return [r for r in rows if stage[0] <= r["before"] < stage[1]]


def outcome_table(rows: list[dict], primitive: str, after: int) -> list[str]:
    """The primitive's training calls from epoch `after` on, by the points' distance."""
    mine = [r for r in rows if r["mode"] == "train" and r["primitive"] == primitive]
    mine = [r for r in mine if r["epoch"] >= after]
    out = [
        f"Training {primitive} calls from epoch {after} on, by the distance of the points "
        "where the call began:",
        "",
        "| distance (mm) | calls | solved after | height (median, mm) |",
        "|---|---|---|---|",
    ]
    edges = [*BINS_MM, np.inf]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = [r for r in mine if lo <= 1000 * r["offset"] < hi]
        if sel:
            solved = np.mean([r["solved"] for r in sel])
            height = 1000 * np.median([r["height"] for r in sel])
            span = f"{lo}-{hi:.0f}" if np.isfinite(hi) else f">= {lo}"
            out.append(f"| {span} | {len(sel)} | {solved:.0%} | {height:.0f} |")
    if len(out) == 4:
        out.append("| (none) | 0 | - | - |")
    return out


def by_period(rows: list[dict], period: int) -> list[tuple[str, str, list[dict]]]:
    """(epochs span, mode, rows) per period of `period` epochs and mode, oldest first."""
    groups: dict[tuple[int, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["epoch"] // period, r["mode"]), []).append(r)
    return [
        (f"{p * period}-{(p + 1) * period - 1}", mode, sel)
        for (p, mode), sel in sorted(groups.items())
    ]


def where_table(rows: list[dict], primitive: str, period: int) -> list[str]:
    """Per period and mode: the calls' distance quartiles and the primitive's share."""
    out = [
        f"Calls by period and mode: distance quartiles (mm) and {primitive}'s share:",
        "",
        f"| epochs | mode | calls | distance 25% / 50% / 75% | {primitive} |",
        "|---|---|---|---|---|",
    ]
    for span, mode, sel in by_period(rows, period):
        q = 1000 * np.percentile([r["offset"] for r in sel], [25, 50, 75])
        share = np.mean([r["primitive"] == primitive for r in sel])
        quart = f"{q[0]:.0f} / {q[1]:.0f} / {q[2]:.0f}"
        out.append(f"| {span} | {mode} | {len(sel)} | {quart} | {share:.0%} |")
    return out


def aim_table(rows: list[dict], primitive: str, period: int) -> list[str]:
    """Per period and mode: where the primitive's calls aimed, from point B (mean and std
    of x and y, mean z): a bias the affordance's box and a flat reward leave standing."""
    out = [
        f"Where {primitive} aimed from B (mm), by period and mode: mean (std) of x, y; mean z:",
        "",
        "| epochs | mode | calls | x | y | z |",
        "|---|---|---|---|---|---|",
    ]
    mine = [r for r in rows if r["primitive"] == primitive and r["aim"] is not None]
    for span, mode, sel in by_period(mine, period):
        v = 1000 * np.array([r["aim"] for r in sel])
        m, sd = v.mean(0), v.std(0)
        out.append(
            f"| {span} | {mode} | {len(v)} | {m[0]:+.0f} ({sd[0]:.0f}) | {m[1]:+.0f} ({sd[1]:.0f}) "
            f"| {m[2]:+.0f} |"
        )
    if len(out) == 4:
        out.append(f"| (no {primitive} calls with a position) | | 0 | | | |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("a", help="point A (Stack: cubeA)")
    ap.add_argument("b", help="point B (Stack: cubeB)")
    ap.add_argument("--stage", type=float, nargs=2, metavar=("LO", "HI"),
                    help="only calls with the task reward before them in [LO, HI)")  # fmt: skip
    ap.add_argument("--primitive", default="release", help="the call whose outcome is read")
    ap.add_argument("--after", type=int,
                    help="first epoch of the outcome table (default: the phase's end)")  # fmt: skip
    ap.add_argument("--aim", metavar="PRIMITIVE",
                    help="also where this primitive aimed from B (Stack: reach)")  # fmt: skip
    ap.add_argument("--period", type=int, default=20, help="epochs per row of the second table")
    ap.add_argument("--out", type=Path, help="write the tables here (markdown) as well")
    args = ap.parse_args(argv)
    if not (args.run / "episodes").is_dir():
        print(f"error: {args.run}: no episodes/ folder; give a run folder with its logs",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.period < 1:
        print(f"error: --period {args.period}: give a number of epochs >= 1", file=sys.stderr)
        return 2
    after = args.after
    if after is None:
        after = saved_spec(args.run / rf.SPEC_YAML).agent.high_entropy.epochs
    try:
        rows = at_stage(call_offsets(args.run, args.a, args.b), args.stage)
    except LookupError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    stage = ""
    if args.stage is not None:
        stage = f", task reward before in [{args.stage[0]}, {args.stage[1]})"
    text = [
        f"### {args.run}: {args.a} to {args.b}{stage}",
        "",
        *outcome_table(rows, args.primitive, after),
        "",
        *where_table(rows, args.primitive, args.period),
    ]
    if args.aim:
        text += ["", *aim_table(rows, args.aim, args.period)]
    print("\n".join(text))
    if args.out:
        args.out.write_text("\n".join(text) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
