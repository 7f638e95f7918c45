"""Copy the compact record of every finished run under a runs folder into bench/results.

Run folders are git-ignored and may not survive to the next session; what must last is
the record `maple report` reads: spec.yaml, run.json, metrics.jsonl, final.json, and the
sweep manifest (sweep.json) of a sweep folder. Checkpoints and episode logs stay behind.

    python bench/keep_runs.py runs/search bench/results/search

The layout under DEST mirrors the one under RUNS (`<name>/<baseline>/seed_<n>/`), so
`maple report DEST` reads it as it reads RUNS. Only runs whose state is `done` are copied
(`--all` copies stopped, killed and failed ones too: their record says so in run.json).
An existing record is overwritten, a run that is not finished is never copied over one.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from maple_cli import run_folder as rf
from maple_cli.sweep.manifest import MANIFEST

RECORD = (rf.SPEC_YAML, rf.RUN_JSON, "metrics.jsonl", "final.json")


def keep(runs: Path, dest: Path, everything: bool = False) -> list[str]:
    """Copy the records; return one line per run folder saying what happened to it."""
    lines = []
    for info in sorted(runs.rglob(rf.RUN_JSON)):
        folder = info.parent
        if dest.resolve() in folder.resolve().parents:
            continue
        state = rf.folder_state(folder).state
        rel = folder.relative_to(runs)
        if state != "done" and not everything:
            lines.append(f"skip {rel} ({state})")
            continue
        out = dest / rel
        out.mkdir(parents=True, exist_ok=True)
        kept = [n for n in RECORD if (folder / n).is_file()]
        for name in kept:
            shutil.copy2(folder / name, out / name)
        lines.append(f"kept {rel} ({state}): {', '.join(kept)}")
    for manifest in sorted(runs.rglob(MANIFEST)):
        out = dest / manifest.relative_to(runs)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(manifest, out)
        lines.append(f"kept {manifest.relative_to(runs)}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="a runs folder (searched recursively)")
    ap.add_argument("dest", type=Path, help="where the records go, e.g. bench/results/search")
    ap.add_argument("--all", action="store_true", help="also runs that did not finish")
    args = ap.parse_args(argv)
    if not args.runs.is_dir():
        print(
            f"error: {args.runs}: no such runs folder; give the folder `maple run "
            "--runs-dir` wrote",
            file=sys.stderr,
        )
        return 2
    lines = keep(args.runs, args.dest, args.all)
    print("\n".join(lines) if lines else f"no run folders under {args.runs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
