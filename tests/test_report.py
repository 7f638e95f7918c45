"""`maple report` on synthetic run folders with known success rates, curves and sketches:
the table's means, stds and seed counts, f_comp against hand-computed values, the health
section, and every output format."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from maple_cli.cli import report as report_cli
from maple_cli.logging.mcap_log import EpisodeLogger
from maple_cli.report.aggregate import TASK_ORDER, build_report
from maple_cli.report.compositionality import f_comp, levenshtein, show, tokens
from maple_cli.report.load import load_runs
from maple_cli.report.render import success_rows

ROOT = Path(__file__).resolve().parents[1]
DEAD_PID = 2**22 + 12345  # above the default pid_max: no such process


def make_run(
    root: Path,
    name: str,
    task: str,
    baseline: str,
    seed: int,
    *,
    success: float | None,
    curve: list[float] = (),
    status: str = "done",
    sketches: list[list[str]] | None = None,
    successes: list[bool] | None = None,
    pid: int = DEAD_PID,
    error: str | None = None,
) -> Path:
    """A run folder as docs/contracts.md describes it (no checkpoint: the report needs none)."""
    d = root / name / baseline / f"seed_{seed}"
    d.mkdir(parents=True)
    info = {
        "name": name, "task": task, "baseline": baseline, "seed": seed, "budget": "quick",
        "status": status, "pid": pid, "epoch": len(curve), "total_epochs": 3, "error": error,
        "updated": "2026-01-01T00:00:00",
    }  # fmt: skip
    (d / "run.json").write_text(json.dumps(info))
    rows = [
        {
            "epoch": e,
            "atomic_steps": 1000 * (e + 1) + seed,
            "reward_norm": y,
            "success_rate": y / 40,
        }  # fmt: skip
        for e, y in enumerate(curve)
    ]
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if success is not None:
        sk = sketches if sketches is not None else [["reach"]] * 4
        ok = successes if successes is not None else [i < round(4 * success) for i in range(4)]
        final = {"success_rate": success, "reward_norm": 50.0, "episodes": len(sk),
                 "atomic_steps": 3000, "sketches": sk, "successes": ok}  # fmt: skip
        (d / "final.json").write_text(json.dumps(final))
    return d


@pytest.fixture
def runs(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    lift = [
        (0, 1.0, [["grasp", "reach", "release"]] * 2 + [["atomic"]], [True, True, False]),
        (1, 0.9, [["grasp", "reach"], ["push", "atomic"]], [True, True]),
        (2, 0.8, [["grasp", "atomic"], ["grasp", "atomic"]], [True, True]),
    ]
    for seed, sr, sk, ok in lift:
        c = [10.0 + seed, 20.0 + seed, 30.0 + seed]
        make_run(root, "lift", "Lift", "maple", seed, success=sr, curve=c, sketches=sk,
                 successes=ok)  # fmt: skip
    make_run(root, "lift", "Lift", "atomic", 0, success=0.5, curve=[5.0, 6.0])
    make_run(root, "lift", "Lift", "atomic", 1, success=0.3, curve=[7.0, 8.0])
    make_run(root, "door", "Door", "maple", 0, success=0.6, curve=[40.0])
    make_run(root, "door", "Door", "maple", 1, success=0.8, curve=[60.0])
    make_run(root, "door", "Door", "atomic", 0, success=0.0, curve=[1.0])
    make_run(root, "door", "Door", "atomic", 1, success=None, curve=[2.0], status="running")
    make_run(root, "door", "Door", "flat", 0, success=None, status="failed",
             error="RuntimeError: CUDA out of memory")  # fmt: skip
    make_run(root, "door", "Door", "flat", 1, success=None, status="running", pid=os.getpid())
    return root


def test_levenshtein_and_f_comp_by_hand() -> None:
    assert levenshtein("kitten", "sitting") == 3
    assert levenshtein([], ["a", "b"]) == 2
    assert f_comp([["reach", "grasp", "reach"]] * 4) == 1.0  # identical
    assert f_comp([["reach", "grasp"], ["push", "release"]]) == 0.0  # disjoint
    # each atomic call is its own token: two all-atomic sketches share nothing
    assert f_comp([["atomic", "atomic"], ["atomic", "atomic"]]) == 0.0
    assert tokens(["a", "atomic", "atomic"], 7) == ["a", (7, 1), (7, 2)]
    assert f_comp([["reach", "atomic"]] * 3) == pytest.approx(0.5)
    # K1=ab, K2=abc, K3=c: pairs 1-1/3, 1-2/2, 1-2/3 -> mean 1/3
    assert f_comp([["a", "b"], ["a", "b", "c"], ["c"]]) == pytest.approx(1 / 3)
    assert f_comp([["reach"]]) is None and f_comp([]) is None
    assert show(["grasp", "atomic", "atomic", "atomic", "reach"]) == "grasp → atomic×3 → reach"


def test_numbers_on_known_runs(runs: Path) -> None:
    loaded, warnings = load_runs(runs)
    assert not warnings and len(loaded) == 11
    rep = build_report(loaded, runs, warnings)
    assert rep.tasks == ["Lift", "Door"] and rep.methods == ["atomic", "flat", "maple"]

    cell = rep.success[("Lift", "maple")]
    assert cell.mean == pytest.approx(90.0) and cell.n == 3 and cell.seeds == [0, 1, 2]
    assert cell.std == pytest.approx(math.sqrt(200 / 3))
    assert rep.success[("Lift", "atomic")].mean == pytest.approx(40.0)
    assert rep.success[("Lift", "atomic")].std == pytest.approx(10.0)
    assert rep.success[("Door", "maple")].mean == pytest.approx(70.0)
    door_atomic = rep.success[("Door", "atomic")]
    assert door_atomic.n == 1 and door_atomic.mean == 0.0  # seed 1 has no final.json
    assert ("Door", "flat") not in rep.success
    assert rep.average["maple"] == (pytest.approx(80.0), 2)
    assert rep.average["atomic"] == (pytest.approx(20.0), 2)

    c = rep.curves["Lift"]["maple"]
    assert c.mean == pytest.approx([11.0, 21.0, 31.0])
    assert c.std == pytest.approx([math.sqrt(2 / 3)] * 3)
    assert c.steps == pytest.approx([1001.0, 2001.0, 3001.0]) and c.n == [3, 3, 3]
    assert rep.curves["Door"]["atomic"].n == [2] and rep.curves["Door"]["atomic"].mean == [1.5]
    s = rep.success_curves["Lift"]["maple"]  # success_rate y / 40, in %
    assert s.mean == pytest.approx([27.5, 52.5, 77.5]) and s.steps == c.steps
    assert s.std == pytest.approx([2.5 * math.sqrt(2 / 3)] * 3)

    # steps to a level: success 25+2.5s, 50+2.5s, 75+2.5s % at 1000 (e + 1) + s steps
    eff = rep.efficiency[("Lift", "maple")]
    assert eff.seeds == 3 and sorted(eff.levels) == [10, 40, 60, 80]
    assert eff.levels[10].values == [1000.0, 1001.0, 1002.0]
    assert eff.levels[40].values == [2000.0, 2001.0, 2002.0]  # 27.5% < 40 at the first
    assert eff.levels[60].values == [3000.0, 3001.0, 3002.0]
    assert eff.levels[80].values == [3002.0] and eff.levels[80].seeds == [2]  # 80% exactly
    lift_atomic = rep.efficiency[("Lift", "atomic")]  # 12.5-20%: 10% only
    assert lift_atomic.levels[10].n == 2 and lift_atomic.levels[40].n == 0
    assert rep.efficiency[("Door", "atomic")].seeds == 2  # the killed seed's evaluations count
    assert ("Door", "flat") not in rep.efficiency  # no evaluation logged

    # per seed: 1.0 (identical), 0.0 (disjoint), 0.5 (grasp + unique atomic)
    fc = rep.fcomp[("Lift", "maple")]
    assert fc.values == pytest.approx([1.0, 0.0, 0.5]) and fc.mean == pytest.approx(0.5)
    assert fc.std == pytest.approx(math.sqrt(1 / 6))
    sk = rep.sketches[("Lift", "maple")]
    assert sk.top[0] == (["grasp", "reach", "release"], 2)
    assert sk.top[1] == (["grasp", "atomic"], 2)
    assert sk.solved == 6 and sk.episodes == 7

    health = "\n".join(rep.health)
    assert "door/atomic/seed_1: killed" in health
    assert "door/flat/seed_0: failed: RuntimeError: CUDA out of memory" in health
    assert "door/flat/seed_1: still running" in health
    assert "Lift/atomic: no run folder for seed(s) 2" in health
    assert not any(h.startswith("Door/") for h in rep.health)  # their folders say why


def test_sweep_manifest_missing_seeds(runs: Path) -> None:
    grid = [
        {"name": "lift", "baseline": "maple", "seed": s, "state": "done",
         "run_dir": f"lift/maple/seed_{s}"}
        for s in range(3)
    ] + [
        {"name": "lift", "baseline": "maple", "seed": 3, "state": "pending", "run_dir": "x"},
        {"name": "door", "baseline": "flat", "seed": 0, "state": "failed", "error": "exit 1"},
        {"name": "door", "baseline": "maple", "seed": 1, "state": "done"},
    ]  # fmt: skip
    (runs / "sweep.json").write_text(json.dumps({"grid": grid}))
    loaded, warnings = load_runs(runs)
    health = build_report(loaded, runs, warnings).health
    missing = [h for h in health if h.startswith("missing")]
    assert missing == [
        "missing: lift/maple seed 3 (pending)",
        "missing: door/flat seed 0 (failed: exit 1)",
    ]


def test_damaged_inputs_give_warnings_not_tracebacks(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    d = make_run(root, "lift", "Lift", "maple", 0, success=0.5, curve=[1.0, 2.0])
    with open(d / "metrics.jsonl", "a") as f:
        f.write('{"epoch": 2, "atomic_st')  # cut off by a kill
    log = EpisodeLogger(d / "episodes")
    for epoch in range(2):
        log.open_segment(epoch)
        info = {"primitive": "reach", "atomic_steps": 3, "eef": [[0.0] * 7] * 3}
        log.log_call(episode=0, call=0, mode="eval", info=info, params=[0.0], reward=0.0,
                     sim_time=epoch + 1.0)  # fmt: skip
        log.log_episode(episode=0, mode="eval", summary={"success": True}, sim_time=epoch + 1.0)
    log.close()
    seg = d / "episodes" / "segment_00000.mcap"
    seg.write_bytes(seg.read_bytes()[:-100])  # a closed segment of a done run, cut
    bad = make_run(root, "door", "Door", "maple", 0, success=None)
    (bad / "run.json").write_text("{not json")
    odd = make_run(root, "stack", "Stack", "maple", 0, success=0.5)
    (odd / "metrics.jsonl").write_bytes(b"\xff\xfe not utf-8\n")
    with open(d / "metrics.jsonl", "a") as f:
        f.write('\n{"epoch": 3, "atomic_steps": 10, "reward_norm": NaN}\n')
        f.write('{"epoch": 4, "atomic_steps": 20, "reward_norm": 3.0, "success_rate": null}\n')
    huge = make_run(root, "wipe", "Wipe", "maple", 0, success=0.5)
    (huge / "run.json").write_text('{"status": "done", "seed": 1e400}')
    loaded, warnings = load_runs(root)
    rep = build_report(loaded, root, warnings)
    health = "\n".join(rep.health)
    assert "metrics.jsonl line 3 is not JSON" in health
    assert "log damaged: segment_00000.mcap" in health
    assert "door/maple/seed_0: run.json unreadable" in health
    assert "stack/maple/seed_0: metrics.jsonl unreadable" in health
    assert "is not an integer (shown as -1)" in health
    assert "1 row(s) without finite numbers" in health
    assert rep.curves["Lift"]["maple"].mean == [1.0, 2.0, 3.0]
    assert rep.success_curves["Lift"]["maple"].mean == [2.5, 5.0]  # no success_rate: left out


@pytest.fixture(scope="module")
def cli() -> typer.Typer:
    app = typer.Typer()
    report_cli.register(app)
    return app


def test_every_output_format(runs: Path, tmp_path: Path, cli: typer.Typer) -> None:
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["report", str(runs), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "90.0 ± 8.2 (3)" in r.stdout and "Final task success rate" in r.stdout
    assert "killed" in r.stdout and "grasp → reach → release" in r.stdout

    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["curves_Door.png", "curves_Lift.png"]
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
    md = (out / "report.md").read_text()
    assert "| Method | Lift | Door | Average |" in md
    assert "| MAPLE | 90.0 ± 8.2 (3) | 70.0 ± 10.0 (2) | 80.0 |" in md
    assert "| Flat | – | – | – |" in md
    assert "| MAPLE | 0.50 ± 0.41 (3) | 1.00 ± 0.00 (2) |" in md
    assert "![curves_Lift](curves_Lift.png)" in md
    assert "| Lift | MAPLE | 1k ± 0k (3/3) | 2k ± 0k (3/3) | 3k ± 0k (3/3) | 3k ± 0k (1/3) |" in md
    assert "| Lift | Atomic | 1k ± 0k (2/2) | – (0/2) | – (0/2) | – (0/2) |" in md
    assert "Atomic steps to a success level" in r.stdout

    r = CliRunner().invoke(cli, ["report", str(runs), "--format", "json", "--no-files"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    cells = {(c["task"], c["method"]): c for c in doc["success"]}
    assert cells[("Lift", "maple")]["n"] == 3 and cells[("Lift", "maple")]["mean"] == 90.0
    assert doc["curves"]["Lift"]["maple"]["mean"] == [11.0, 21.0, 31.0]
    assert doc["success_curves"]["Lift"]["maple"]["mean"] == pytest.approx([27.5, 52.5, 77.5])
    levels = {(c["task"], c["method"], c["level"]): c for c in doc["steps_to_level"]}
    assert levels[("Lift", "maple", 80)]["values"] == [3002.0]
    assert levels[("Lift", "maple", 80)]["of_seeds"] == 3
    assert (
        levels[("Lift", "atomic", 80)]["n"] == 0 and levels[("Lift", "atomic", 80)]["mean"] is None
    )
    assert any("killed" in h for h in doc["health"])
    r = CliRunner().invoke(cli, ["report", str(runs), "--json", "--no-files"])
    assert r.exit_code == 0 and json.loads(r.stdout) == doc

    r = CliRunner().invoke(cli, ["report", str(runs), "-f", "csv", "--no-files"])
    rows = list(csv.DictReader(io.StringIO(r.stdout)))
    lift = next(x for x in rows if x["task"] == "Lift" and x["method"] == "MAPLE"
                and x["metric"] == "success_rate_pct")  # fmt: skip
    assert float(lift["mean"]) == 90.0 and lift["n_seeds"] == "3" and lift["seeds"] == "0 1 2"
    assert any(x["metric"] == "f_comp" for x in rows)
    to80 = [x for x in rows if x["metric"] == "atomic_steps_to_80pct"]
    assert [(x["task"], x["method"], x["seeds"]) for x in to80] == [
        ("Door", "MAPLE", "0 1"),  # 40 / 40 = 100%, 60 / 40 = 150%
        ("Lift", "MAPLE", "2"),
    ]

    r = CliRunner().invoke(cli, ["report", str(runs), "-f", "markdown", "--no-files"])
    assert r.exit_code == 0 and r.stdout.startswith("# MAPLE results")


def test_bad_input_exit_2(tmp_path: Path, cli: typer.Typer) -> None:
    r = CliRunner().invoke(cli, ["report", str(tmp_path / "nope")])
    assert r.exit_code == 2 and "no such folder" in r.stderr and "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["report", str(tmp_path)])
    assert r.exit_code == 2 and "no run folders" in r.stderr
    r = CliRunner().invoke(cli, ["report", str(tmp_path), "--format", "html"])
    assert r.exit_code == 2 and "--format 'html'" in r.stderr
    (tmp_path / "afile").write_text("")
    r = CliRunner().invoke(cli, ["report", str(tmp_path / "afile")])
    assert r.exit_code == 2 and "is a file, not a folder" in r.stderr


def test_report_files_are_written_all_or_none(runs: Path, tmp_path: Path, cli: typer.Typer) -> None:
    """A report file that cannot be replaced (a folder in its place) leaves nothing new."""
    out = tmp_path / "out"
    (out / "report.csv").mkdir(parents=True)
    r = CliRunner().invoke(cli, ["report", str(runs), "--out", str(out)])
    assert r.exit_code == 2 and "report.csv: is a folder" in r.stderr, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["report.csv"]
    (tmp_path / "afile").write_text("")
    r = CliRunner().invoke(cli, ["report", str(runs), "--out", str(tmp_path / "afile")])
    assert r.exit_code == 2 and "is a file; give a folder" in r.stderr


def test_maple_entry_point(runs: Path, tmp_path: Path) -> None:
    """The installed command path: `python -m maple_cli report`."""
    p = subprocess.run(
        [sys.executable, "-m", "maple_cli", "report", str(runs), "-f", "markdown",
         "--out", str(tmp_path / "o")],
        capture_output=True, text=True, cwd=ROOT, timeout=60,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "| Atomic | 40.0 ± 10.0 (2) | 0.0 ± 0.0 (1) | 20.0 |" in p.stdout
    md = (tmp_path / "o" / "report.md").read_text()
    assert "| Atomic | 40.0 ± 10.0 (2) | 0.0 ± 0.0 (1) | 20.0 |" in md
    for figure in ("curves_Lift.png", "curves_Door.png"):  # written and linked
        assert f"]({figure})" in md and (tmp_path / "o" / figure).stat().st_size > 5000


def test_sketches_from_mcap_when_final_json_has_none(tmp_path: Path) -> None:
    """Without sketches in final.json, f_comp uses the last logged evaluation's solved
    episodes (an earlier evaluation's are not the final policy's)."""
    root = tmp_path / "runs"
    d = make_run(root, "stack", "Stack", "maple", 0, success=0.5, curve=[1.0])
    final = json.loads((d / "final.json").read_text())
    del final["sketches"], final["successes"]
    (d / "final.json").write_text(json.dumps(final))
    log = EpisodeLogger(d / "episodes")
    t = 0.0
    plan = {0: [(["push"], True)] * 2,
            1: [(["grasp", "reach", "release"], True), (["grasp", "reach"], True),
                (["atomic"], False)]}  # fmt: skip
    for epoch, episodes in plan.items():
        log.open_segment(epoch)
        for ep, (sketch, ok) in enumerate(episodes):
            for call, name in enumerate(sketch):
                t += 1.0
                log.log_call(episode=ep, call=call, mode="eval", info={"primitive": name,
                             "atomic_steps": 1}, params=[], reward=0.0, sim_time=t)  # fmt: skip
            log.log_episode(episode=ep, mode="eval", summary={"success": ok, "epoch": epoch},
                            sim_time=t)  # fmt: skip
    log.close()
    loaded, warnings = load_runs(root)
    rep = build_report(loaded, root, warnings)
    assert rep.fcomp[("Stack", "maple")].values == pytest.approx([2 / 3])
    assert rep.sketches[("Stack", "maple")].solved == 2
    assert any("used the logged mcap epoch 1" in w for w in rep.warnings)


def test_odd_values_never_raise(tmp_path: Path, cli: typer.Typer) -> None:
    root = tmp_path / "runs"
    d = make_run(root, "lift", "Lift", "maple", 0, success=0.5, curve=[1.0])
    (d / "run.json").write_text(json.dumps({"name": 3, "task": None, "seed": "x", "status": 7}))
    (d / "metrics.jsonl").write_text('[1, 2]\n{"epoch": "one", "reward_norm": 5}\n\n')
    (d / "final.json").write_text(json.dumps({"success_rate": "high", "sketches": "abc"}))
    e = make_run(root, "lift", "Lift", "flat", 0, success=0.2)
    (e / "final.json").write_text(json.dumps({"success_rate": 0.2, "sketches": [1, ["reach"]],
                                              "successes": [True, "yes"]}))  # fmt: skip
    (root / "sweep.json").write_text(json.dumps({"grid": [1, {"seed": []}]}))
    r = CliRunner().invoke(cli, ["report", str(root), "-f", "json", "--no-files"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [(c["task"], c["method"], c["mean"]) for c in doc["success"]] == [("Lift", "flat", 20.0)]
    health = " ".join(doc["health"])
    assert "seed 'x' is not an integer" in health and "no success_rate" in health
    assert "unknown status '7'" in health


def test_kept_records_report_like_the_run_folders(tmp_path: Path) -> None:
    """bench/keep_runs.py copies a finished run's compact record (not its checkpoints or
    episode logs, not an unfinished run) and `maple report` reads the copy as the original."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import keep_runs
    finally:
        sys.path.pop(0)
    root = tmp_path / "runs"
    done = make_run(root, "stack", "Stack", "maple", 0, success=0.75, curve=[1.0, 2.0])
    (done / "checkpoints").mkdir()
    (done / "checkpoints" / "latest.pt").write_bytes(b"x")
    (done / "episodes").mkdir()
    make_run(root, "stack", "Stack", "maple", 1, success=None, curve=[1.0], status="running")
    dest = tmp_path / "kept"
    lines = keep_runs.keep(root, dest)
    assert lines == [
        "kept stack/maple/seed_0 (done): run.json, metrics.jsonl, final.json",
        "skip stack/maple/seed_1 (killed)",
    ]
    kept = dest / "stack" / "maple" / "seed_0"
    assert sorted(p.name for p in kept.iterdir()) == ["final.json", "metrics.jsonl", "run.json"]
    assert not (dest / "stack" / "maple" / "seed_1").exists()
    (root / "stack" / "maple" / "seed_1" / "run.json").unlink()
    a, b = (build_report(load_runs(d)[0], d, []) for d in (root, dest))
    assert a.success == b.success and a.curves == b.curves
    assert a.success[("Stack", "maple")].mean == pytest.approx(75.0)


def test_eval_window_means_only_the_epochs_asked_for(tmp_path: Path, capsys) -> None:
    """bench/eval_window.py: per run under a folder, the mean success and reward of the
    evaluations with epoch in [LO, HI] (both ends kept, the rest left out), the window's
    lowest and highest success and the final evaluation's; a run with no evaluation in the
    window says 0; a path with no run, or a window given high to low, exits 2."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import eval_window
    finally:
        sys.path.pop(0)
    root = tmp_path / "runs"
    make_run(root, "stack", "Stack", "maple", 0, success=0.5, curve=[4.0, 8.0, 12.0, 40.0])
    make_run(root, "stack", "Stack", "maple", 1, success=None, curve=[2.0], status="stopped")
    assert eval_window.main([str(root), "--epochs", "1", "2", "--json"]) == 0
    a, b = json.loads(capsys.readouterr().out)
    assert a["evaluations"] == 2 and a["final"] == 0.5
    assert a["success_mean"] == pytest.approx((0.2 + 0.3) / 2)
    assert a["reward_mean"] == pytest.approx(10.0)
    assert (a["success_min"], a["success_max"]) == (pytest.approx(0.2), pytest.approx(0.3))
    assert b == {"run": str(root / "stack" / "maple" / "seed_1"), "evaluations": 0, "final": None}
    assert eval_window.main([str(root), "--epochs", "1", "3"]) == 0
    table = capsys.readouterr().out
    assert "| 3 | 50.0% | 20-100% | 20.0 | 50% |" in table and "| 0 | - | - | - | - |" in table
    assert eval_window.main([str(tmp_path / "none"), "--epochs", "0", "3"]) == 2
    assert "no run folder" in capsys.readouterr().err
    assert eval_window.main([str(root), "--epochs", "3", "0"]) == 2


def test_medoid_is_the_sketch_closest_to_the_others() -> None:
    from maple_cli.report.compositionality import medoid

    sk = [["grasp", "reach", "release"], ["grasp", "reach"], ["push"], ["grasp", "reach"]]
    # distances to the others: 1+3+1=5, 1+2+0=3, 3+2+2=7, 3 (tie with index 1: earliest wins)
    assert medoid(sk) == (1, 3)
    # atomic calls are unique tokens, as in f_comp: two "atomic" never match
    assert medoid([["atomic"], ["atomic"], ["reach"]]) == (0, 2)
    with pytest.raises(ValueError):
        medoid([])


def test_sketch_command(tmp_path: Path) -> None:
    from maple_cli.cli import app

    root = tmp_path / "runs"
    sk = [["grasp", "reach", "release"], ["grasp", "reach"], ["push"], ["grasp", "reach"]]
    run = make_run(root, "can", "PickPlaceCan", "maple", 0, success=0.75, curve=[1.0],
                   sketches=sk, successes=[True, True, False, True])  # fmt: skip
    r = CliRunner().invoke(app, ["sketch", str(run), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    # the push episode failed, so it is not a candidate: index 1 of the solved three
    assert doc["sketch"] == ["grasp", "reach"] and doc["solved"] == 3
    # a record without solved_calls (or logs) keeps whole sketches and says so
    assert doc["total_distance"] == 1 and doc["source"] == "final.json (whole episodes)"
    none = make_run(root, "can", "PickPlaceCan", "maple", 1, success=0.0, curve=[1.0],
                    sketches=[["push"]], successes=[False])  # fmt: skip
    for args, message in [
        ([str(none)], "no solved episode"),
        ([str(tmp_path / "nowhere")], "no such folder"),
        ([str(root)], "no run.json"),
    ]:
        r = CliRunner().invoke(app, ["sketch", *args])
        assert r.exit_code == 2 and message in r.output, r.output


def test_sketch_is_cut_after_the_solving_call(tmp_path: Path) -> None:
    """`maple sketch` and the report (f_comp, most frequent sketches) take each solved
    sketch up to the call that first solved the task (final.json's solved_calls, else the
    logged calls' task_success_any)."""
    from maple_cli.cli import app

    root = tmp_path / "runs"
    sk = [["grasp", "reach", "release", "release", "release"], ["grasp", "reach", "push"],
          ["atomic", "grasp", "reach", "release", "atomic"]]  # fmt: skip
    run = make_run(root, "can", "PickPlaceCan", "maple", 0, success=1.0, curve=[1.0],
                   sketches=sk, successes=[True] * 3)  # fmt: skip
    final = json.loads((run / "final.json").read_text())
    final["solved_calls"] = [3, 2, 4]
    (run / "final.json").write_text(json.dumps(final))
    r = CliRunner().invoke(app, ["sketch", str(run), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    # cut: [grasp reach release], [grasp reach], [atomic grasp reach release]; distances
    # 1+2=3, 1+3=4, 2+3=5 (uncut, the second would be the medoid)
    assert doc["sketch"] == ["grasp", "reach", "release"] and doc["source"] == "final.json"
    cut = [sk[0][:3], sk[1][:2], sk[2][:4]]
    loaded, warnings = load_runs(root)
    assert loaded[0].solved_eval_sketches() == (cut, "final.json")
    rep = build_report(loaded, root, warnings)
    assert rep.sketches[("PickPlaceCan", "maple")].top[0] == (cut[0], 1)
    assert rep.fcomp[("PickPlaceCan", "maple")].values == [pytest.approx(f_comp(cut))]
    assert f_comp(cut) != pytest.approx(f_comp(sk))

    # the same episodes, known only from the logs
    del final["sketches"], final["successes"], final["solved_calls"]
    (run / "final.json").write_text(json.dumps(final))
    log = EpisodeLogger(run / "episodes")
    log.open_segment(4)
    t = 0.0
    for ep, (names, cut) in enumerate(zip(sk, [3, 2, 4], strict=True)):
        for call, name in enumerate(names):
            t += 1.0
            info = {"primitive": name, "atomic_steps": 1, "task_success_any": call + 1 >= cut}
            log.log_call(episode=ep, call=call, mode="eval", info=info, params=[], reward=0.0,
                         sim_time=t)  # fmt: skip
        log.log_episode(episode=ep, mode="eval", summary={"success": True, "epoch": 4},
                        sim_time=t)  # fmt: skip
    log.close()
    r = CliRunner().invoke(app, ["sketch", str(run), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["sketch"] == ["grasp", "reach", "release"] and doc["source"] == "mcap epoch 4"


def test_skill_maps_from_final_call_steps(tmp_path: Path) -> None:
    """A skill map per (task, method) with solved final episodes that carry call_steps,
    each row cut after its solving call where solved_calls says; a record without
    call_steps (older runs) gets none, and the report says nothing false."""
    from maple_cli.cli import app

    root = tmp_path / "runs"
    for seed in (0, 1):
        d = make_run(root, "lift", "Lift", "maple", seed, success=0.5, curve=[1.0, 2.0],
                     sketches=[["grasp", "reach", "atomic"], ["push"]],
                     successes=[True, False])  # fmt: skip
        final = json.loads((d / "final.json").read_text())
        final["call_steps"] = [[14 + seed, 15, 1], [9]]
        if seed == 1:  # solved at its second call: the row ends there
            final["solved_calls"] = [2, None]
        (d / "final.json").write_text(json.dumps(final))
    make_run(root, "stack", "Stack", "maple", 0, success=1.0, curve=[3.0])  # no call_steps
    loaded, warnings = load_runs(root)
    rep = build_report(loaded, root, warnings)
    rows = rep.skills[("Lift", "maple")]
    assert [(r.seed, r.sketch, r.steps) for r in rows] == [
        (0, ["grasp", "reach", "atomic"], [14, 15, 1]),
        (1, ["grasp", "reach"], [15, 15]),
    ]
    assert ("Stack", "maple") not in rep.skills
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["report", str(root), "--out", str(out)])
    assert r.exit_code == 0, r.output
    png = out / "skills_Lift_maple.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob("skills_Stack*"))
    md = (out / "report.md").read_text()
    assert "## Skill maps" in md and "(skills_Lift_maple.png)" in md
    assert "Skill maps: " in r.output


def smoke_run(task: str, runs: Path, overrides: list[str] | None = None) -> Path:
    """A real `maple run` of a task at the smoke budget with test_runner's SHORT
    settings (and `overrides`), into `runs`; its run folder."""
    from test_runner import SHORT

    from maple_cli.cli import app

    args = ["run", f"specs/{task}.yaml", "--budget", "smoke", "--no-progress",
            "--runs-dir", str(runs)]  # fmt: skip
    for o in [*SHORT, *(overrides or [])]:
        args += ["--set", o]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    return runs / task / "maple" / "seed_0"


def test_signals_tables_from_a_real_run(tmp_path: Path) -> None:
    """bench/signals.py on a real (short) Lift run: one metrics row per evaluation, the
    call-reward column is the mean logged reward of the window's training calls, scaled to
    reward_scale * r / (1 - gamma) with the run's own settings, the atomic table holds
    the mean (std) of the window's atomic calls' parameters, and the stage table bins
    atomic calls by the reward before them (on calls written out)."""
    from maple_cli.logging.readers import read_calls

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import signals
    finally:
        sys.path.pop(0)
    run = smoke_run("lift", tmp_path, ["agent.gamma=0.9", "agent.reward_scale=2.0"])
    out = tmp_path / "signals.md"
    assert signals.main([str(run), "--out", str(out)]) == 0
    rows = [line for line in out.read_text().splitlines() if line.startswith("| 1 |")]
    assert len(rows) == 3  # the evaluation row, the training window, its atomic calls
    calls = [c for c in read_calls(run, ("train",)) if not c.get("discard")]
    mean = sum(float(c["reward"]) for c in calls) / len(calls)
    assert rows[1].endswith(f"| {mean:.2f} ({2.0 * mean / (1 - 0.9):.0f}) |")
    atomic = [c["params"] for c in calls if c["primitive"] == "atomic"]
    assert atomic, "the smoke run's random calls include atomic ones"
    dy = [p[1] for p in atomic]
    mean_dy = sum(dy) / len(dy)
    std_dy = (sum((v - mean_dy) ** 2 for v in dy) / len(dy)) ** 0.5
    table = signals.atomic_table(calls, [1], ("dx", "dy", "dz", "dyaw", "grip"))
    assert table[0].startswith("| up to epoch | atomic calls | dx | dy | dz |")
    assert table[2].startswith(f"| 1 | {len(atomic)} | ")
    assert table[2].split(" | ")[3] == f"{mean_dy:+.2f} ({std_dy:.2f})"

    # the stage table on calls written out: episode 1 earns 0.2, then two atomic calls
    # (dy -0.5: +0.4 -> stage 0.6; dy +0.8: -0.1 -> 0.5); episode 2 (epoch 3, after the
    # phase) earns 0.9, then dy -0.9 (-0.5). Stages at 0.5: < 0.5, >= 0.5.
    def call(ep: int, epoch: int, prim: str, dy: float, r: float) -> dict:
        return {"episode": ep, "epoch": epoch, "primitive": prim, "params": [0, dy, 0],
                "task_reward": r}  # fmt: skip

    hand = [call(1, 0, "grasp", 0, 0.2), call(1, 0, "atomic", -0.5, 0.6),
            call(1, 1, "atomic", 0.8, 0.5), call(2, 3, "reach", 0, 0.9),
            call(2, 3, "atomic", -0.9, 0.4)]  # fmt: skip
    stages = signals.stage_table(hand, ("dx", "dy", "dz"), "dy", [0.5], phase=2)
    assert stages[2] == "| epochs | reward < 0.5 | reward >= 0.5 |"
    phase_row = "| 0-1 (phase) | 1: -0.50; +0.400 (1) / - (0) | 1: +0.80; - (0) / -0.100 (1) |"
    assert stages[4] == phase_row
    assert stages[5] == "| 2-21 | 0 | 1: -0.90; -0.500 (1) / - (0) |"
    assert signals.stage_table(hand[:1], (), "dy", [0.5], phase=2) == [
        "(no atomic training calls logged)"
    ]
    # what was chosen per stage: episode 1's calls after its first are both atomic, at
    # stages 0 (0.2 before) and 1 (0.6 before); episode 2's one call, atomic at stage 1
    choice = signals.choice_table(hand, [0.5], phase=2, mode="training")
    assert choice[2] == "| epochs | reward before | n | atomic | grasp | reach |"
    assert choice[4:] == [
        "| 0-1 (phase) | < 0.5 | 1 | 100% | 0% | 0% |",
        "| 0-1 (phase) | >= 0.5 | 1 | 100% | 0% | 0% |",
        "| 2-21 | >= 0.5 | 1 | 100% | 0% | 0% |",
    ]
    # what releases led to: from 0.9 (stage 1), one ends at 0.1 (stage 0, -0.8), one stays
    # at 0.7 (+0.2 from 0.5); the rows come out in period, then stage, order
    rel = [call(3, 4, "reach", 0, 0.9), call(3, 4, "release", 0, 0.1),
           call(4, 0, "reach", 0, 0.5), call(4, 0, "release", 0, 0.7)]  # fmt: skip
    outcome = signals.outcome_table(rel, "release", [0.5], phase=2)
    assert outcome[2] == "| epochs | reward before | n | mean change | after < 0.5 | after >= 0.5 |"
    assert outcome[4:] == [
        "| 0-1 (phase) | >= 0.5 | 1 | +0.200 | 0% | 100% |",
        "| 2-21 | >= 0.5 | 1 | -0.800 | 100% | 0% |",
    ]
    assert signals.outcome_table(rel, "grasp", [0.5], phase=2) == [
        "(no grasp training calls after a first call logged)"
    ]

    # atomic runs from reward >= 0.5 after the phase (epoch >= 2): episode 5 starts one at
    # 0.6 (dy -1, -1.5: length 2, solved on its second call); episode 6's run of three
    # (dy -1 each) is cut by a reach, then starts again for one call; the phase's calls
    # and a run from below 0.5 do not count
    def step(ep: int, prim: str, dy: float, r: float, ok: bool = False) -> dict:
        return {**call(ep, 5, prim, dy, r), "task_success": ok}

    streak = [step(5, "reach", 0, 0.6), step(5, "atomic", -1, 0.7),
              step(5, "atomic", -1.5, 1.0, True), step(6, "reach", 0, 0.8),
              step(6, "atomic", -1, 0.8), step(6, "atomic", -1, 0.8),
              step(6, "atomic", -1, 0.8), step(6, "reach", 0, 0.8),
              step(6, "atomic", 0.5, 0.8), step(7, "reach", 0, 0.1),
              step(7, "atomic", -1, 0.1), call(1, 0, "grasp", 0, 0.9),
              call(1, 0, "atomic", -1, 0.9)]  # fmt: skip
    runs = signals.streak_table(streak, ("dx", "dy", "dz"), "dy", 0.5, phase=2)
    assert runs[4] == "| 3 | 1 | 1 | 1 | 0 | 0 | 0 (0%) | -3.00 | 1 of 1 | 1 |"
    assert signals.streak_table(streak[:1], ("dx", "dy"), "dy", 0.5, phase=2) == [
        "(no atomic training runs from task reward >= 0.5 after the phase)"
    ]
    real = tmp_path / "stages.md"
    argv = [str(run), "--stages", "0.5", "--outcomes", "release", "--streaks", "0.5"]
    argv += ["--out", str(real)]
    assert signals.main(argv) == 0
    text = real.read_text()
    assert "| epochs | reward < 0.5 | reward >= 0.5 |" in text
    assert "evaluation calls by period" in text and "release calls by period" in text
    assert "atomic runs after the phase from task reward >= 0.5" in text or (
        "(no atomic training runs from task reward >= 0.5 after the phase)" in text
    )
    assert signals.main([str(run), "--outcomes", "release"]) == 2  # needs --stages
    assert signals.main([str(run), "--streaks", "1.5"]) == 2  # needs --stages
    assert signals.main([str(run), "--stages", "0.5", "--entry", "yaw9"]) == 2
    assert signals.main([str(tmp_path / "nowhere")]) == 2


def test_paper_table_matches_the_papers_own_averages() -> None:
    """The transcribed table against the averages the paper's text states (MAPLE 90%,
    Atomic 19%, Flat 36%, Open Loop 41%, DAC 11%, Non-Atomic 79%): a cell copied wrong by
    8 points or more moves its row's mean by 1."""
    from maple_cli.report.paper import PAPER_SUCCESS

    stated = {"maple": 90, "atomic": 19, "flat": 36, "open_loop": 41, "dac": 11,
              "non_atomic": 79}  # fmt: skip
    assert set(PAPER_SUCCESS) == set(stated)
    for method, average in stated.items():
        cells = PAPER_SUCCESS[method]
        assert list(cells) == TASK_ORDER
        # the paper rounds one way or the other (MAPLE 90.6 -> 90, Open Loop 40.6 -> 41)
        assert abs(sum(m for m, _ in cells.values()) / len(cells) - average) < 1, method


def test_report_paper_rows(tmp_path: Path) -> None:
    """`--paper` puts the paper's row beneath each method it reports, for our tasks only,
    its average over the tasks of our row; labelled methods (demos) get none."""
    from maple_cli.cli import app

    root = tmp_path / "runs"
    make_run(root, "lift", "Lift", "maple", 0, success=0.5, curve=[1.0])
    make_run(root, "peg", "PegInsertion", "atomic", 0, success=0.1, curve=[1.0])
    make_run(root, "peg", "PegInsertion", "maple_demos", 0, success=0.75, curve=[1.0])
    loaded, warnings = load_runs(root)
    plain = build_report(loaded, root, warnings)
    assert plain.paper == {} and "paper" not in " ".join(r[0] for r in success_rows(plain))
    rep = build_report(loaded, root, warnings, paper=True)
    assert rep.paper == {
        ("Lift", "maple"): (100.0, 0.0), ("PegInsertion", "maple"): (100.0, 0.0),
        ("Lift", "atomic"): (98.0, 2.4), ("PegInsertion", "atomic"): (0.0, 0.0),
    }  # fmt: skip
    assert rep.paper_average == {"maple": (100.0, 1), "atomic": (0.0, 1)}
    rows = {r[0]: r[1:] for r in success_rows(rep)}
    assert rows["Atomic, paper"] == ["98.0 ± 2.4 (5)", "0.0 ± 0.0 (5)", "0.0 (1/2 tasks)"]
    assert rows["MAPLE, paper"] == ["100.0 ± 0.0 (5)", "100.0 ± 0.0 (5)", "100.0 (1/2 tasks)"]
    assert "MAPLE + plan demos, paper" not in rows
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["report", str(root), "--paper", "--out", str(out)])
    assert r.exit_code == 0, r.output
    md = (out / "report.md").read_text()
    assert "| Atomic, paper | 98.0 ± 2.4 (5) |" in md and "Rows marked 'paper'" in md
    doc = json.loads((out / "report.json").read_text())
    assert {"task": "Lift", "method": "atomic", "mean": 98.0, "std": 2.4, "n": 5} in doc["paper"]
    csv_text = (out / "report.csv").read_text()
    assert "paper_success_rate_pct,Lift,Atomic,98.0000,2.4000,5," in csv_text


def test_health_names_a_seed_recorded_twice(tmp_path: Path) -> None:
    """Two finished records of one (task, method, seed), as copied search rounds give,
    would each count as a seed: the health section says so and names both folders."""
    root = tmp_path / "runs"
    make_run(root / "r7", "can", "PickPlaceCan", "maple", 100, success=0.0, curve=[1.0])
    make_run(root / "r16", "can", "PickPlaceCan", "maple", 100, success=0.5, curve=[1.0])
    make_run(root / "r16", "can", "PickPlaceCan", "maple", 0, success=0.5, curve=[1.0])
    loaded, warnings = load_runs(root)
    rep = build_report(loaded, root, warnings)
    assert rep.success[("PickPlaceCan", "maple")].n == 3
    lines = [h for h in rep.health if "finished runs" in h]
    assert lines == [
        "PickPlaceCan/maple seed 100: 2 finished runs (r16/can/maple/seed_100, "
        "r7/can/maple/seed_100), each counted as a seed in the table; report a folder that "
        "holds one of them"
    ]


def test_reset_choice_reads_the_greedy_call_from_the_reset(tmp_path: Path) -> None:
    """bench/reset_choice.py on a real (short) Lift run: per seed, pi_t over the primitives
    sums to 1, the greedy pick is pi_t's argmax and the episode's first call, Q's argmax is
    that of its row, and Q is the twin critics' min at the heads' greedy parameters (tanh of
    the means, moved off 0 in the checkpoint) from the seed's reset state (recomputed here);
    the summary's greedy shares sum to 1, its no-op terms are (1 - gamma) Q_best and Q_best
    - sum_k pi_k Q_k, and a solved episode is never stuck. A folder without a checkpoint
    exits 2."""
    import numpy as np
    import torch

    from maple_cli import run_folder as rf
    from maple_cli.envs.factory import build_env

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import probe_agent
        import reset_choice
    finally:
        sys.path.pop(0)
    run = smoke_run("lift", tmp_path)
    state = rf.load_checkpoint(run)  # greedy means away from 0, where tanh(m) = m no longer
    d = state["agent"]["meta"]["d"]
    state["agent"]["heads"]["biases.2"][..., :d] += 1.5
    rf.save_checkpoint(run, state)
    names, gamma, rows = reset_choice.reset_rows(run, [500, 501])
    assert gamma == probe_agent.load_agent(run)[0].agent.gamma
    assert names == ["atomic", "reach", "grasp", "push", "release"]
    spec, agent, _ = probe_agent.load_agent(run)
    env = build_env(spec)
    try:
        for r in rows:
            assert sum(r["pi"]) == pytest.approx(1.0, abs=1e-5)
            assert r["greedy"] == int(np.argmax(r["pi"])) and names[r["greedy"]] == r["calls"][0]
            assert r["q_argmax"] == int(np.argmax(r["q"]))
            o = torch.as_tensor(env.reset(r["seed"]), dtype=torch.float32)[None]
            with torch.no_grad():
                x = torch.tanh(agent._mean_log_std(agent.heads(o))[0])
                q = agent.critic.all_primitives(o, x, frozen=True).min(0).values[:, 0]
            assert r["q"] == pytest.approx(q.tolist(), rel=1e-5)
            assert r["v"] == pytest.approx(float(np.dot(r["pi"], r["q"])), rel=1e-6)
            assert r["stuck_at"] is None or not r["solved"]
    finally:
        env.close()
    s = reset_choice.summary(names, gamma, rows)
    assert s["states"] == 2 and sum(s["greedy_share"].values()) == pytest.approx(1.0)
    best = np.array([max(r["q"]) for r in rows])
    v = np.array([np.dot(r["pi"], r["q"]) for r in rows])
    assert s["discount_term_median"] == pytest.approx(float(np.median((1 - gamma) * best)))
    assert s["spread_term_median"] == pytest.approx(float(np.median(best - v)))
    text = reset_choice.render(run, names, gamma, rows, first=3)
    assert "| 500 |" in text and "| 501 |" in text and "Greedy picks:" in text
    assert reset_choice.main([str(tmp_path / "none")]) == 2


def test_bellman_residual_and_padding_bonus_on_real_runs(tmp_path: Path) -> None:
    """bench/bellman_residual.py on a real (short) Lift run: a residual is Q minus the
    agent's own critic target drawn with the agent's noise (recomputed here, one draw); the
    replay batch is the checkpoint's newest transitions; the greedy batch has a row per call
    that the episode went on after, its s' the next call's s. bench/padding_bonus.py: push
    (which reads all 7 entries) has no bonus; on the plain run the padding moves Q of some
    primitive (std > 0); with agent.mask_unused_params every primitive's bonus and std is 0.
    Folders without a checkpoint exit 2."""
    import numpy as np
    import torch

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import bellman_residual as br
        import padding_bonus
        import probe_agent
    finally:
        sys.path.pop(0)
    run = smoke_run("lift", tmp_path / "plain")
    spec, agent, state = probe_agent.load_agent(run)
    data = br.replay_batch(state, spec.agent.max_calls, 50)
    idx, obs = probe_agent.newest(state, 50)
    assert torch.equal(data["obs"], obs) and len(data["reward"]) == min(50, state["buffer"]["size"])
    g = agent.gen.get_state()
    got = br.residuals(agent, data, draws=1)
    agent.gen.set_state(g)
    with torch.no_grad():
        y = agent.critic_target(data, agent.draw_noise(len(got)))
        q = agent.critic(data["obs"], data["action"], data["params"]).min(0).values
    np.testing.assert_allclose(got, (q - y).numpy(), rtol=1e-5, atol=1e-4)
    greedy = br.greedy_batch(probe_agent.greedy_episodes(run, "Lift", [500], br.greedy_row))
    assert torch.equal(greedy["obs"][1:], greedy["next_obs"][:-1])
    assert greedy["call_index"].tolist() == list(range(len(greedy["obs"])))
    m = br.measure(run, 50, [500], draws=2)
    assert m["replay"]["all"]["n"] == len(got) and m["greedy"]["all"]["n"] == len(greedy["obs"])
    assert "| all |" in br.render(m)

    plain = padding_bonus.bonus(run, [500, 501], samples=64)
    zero = pytest.approx(0.0, abs=1e-7)  # identical rows of one batch

    def no_bonus(r: dict) -> bool:  # a Q of a batch of 1 against the mean of 64: float noise
        return r["std"] == zero and abs(r["bonus"]) <= 1e-5 * max(1.0, abs(r["q_greedy"]))

    assert no_bonus(plain["push"])
    assert max(r["std"] for r in plain.values()) > 1e-5  # a short run: a small critic
    masked = smoke_run("lift", tmp_path / "masked", ["agent.mask_unused_params=true"])
    for r in padding_bonus.bonus(masked, [500], samples=64).values():
        assert no_bonus(r)
    for tool in (br, padding_bonus):
        assert tool.main([str(tmp_path / "none")]) == 2


def test_agent_peg_door_and_cleanup_probes_on_real_runs(tmp_path: Path) -> None:
    """bench/probe_agent.py and bench/peg_alignment.py on a real (short) PegInsertion run:
    a row per primitive with a positive noise per parameter dimension; with --push-after 0
    every call is the straight push (dy -1, gripper closed), so the critic's Q of the call
    made is Q(push); with --fix the named entries of every atomic call are the given values.
    bench/door_latch.py on a real Door run: the hinge it reads is the one robosuite's
    success test reads (open past 0.3 rad). bench/cleanup_legs.py on a real Cleanup run:
    success exactly when both legs it reads hold (spam in the bin, jello at the corner). A
    run of another task is refused by each; their shared call table (probe_agent.call_table)
    shows every N-th call and the last. The probe's raw task logits: past the clamp where
    the checkpoint's bias puts them."""
    from maple_cli import run_folder as rf

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import cleanup_legs
        import door_latch
        import peg_alignment
        import probe_agent
    finally:
        sys.path.pop(0)
    run, lift = smoke_run("peg_insertion", tmp_path), smoke_run("lift", tmp_path)
    out = probe_agent.probe(run, n=64)
    assert [row["k"] for row in out["rows"]] == list(range(5))
    assert all(len(row["std"]) == 7 and min(row["std"]) > 0 for row in out["rows"])
    assert all(row["beyond_clamp"] == 0.0 for row in out["rows"])  # a short run: small logits
    state = rf.load_checkpoint(run)  # atomic's raw logit past the clamp, everywhere
    state["agent"]["task"]["biases.2"][..., 0] += 50.0
    rf.save_checkpoint(run, state)
    moved = probe_agent.probe(run, n=64)["rows"]
    assert moved[0]["beyond_clamp"] == 1.0 and moved[0]["logit"] > out["rows"][0]["logit"] + 40
    assert [r["beyond_clamp"] for r in moved[1:]] == [0.0] * 4
    rows = peg_alignment.traces(run, [7], push_after=0)[7]
    assert rows and all(row["primitive"] == "atomic" for row in rows)
    assert all(row["params"] == [0.0, -1.0, 0.0, 0.0, 1.0] for row in rows)
    assert all(row["q"] == row["q_push"] for row in rows)
    only_atomic = smoke_run("peg_insertion", tmp_path / "atomic", ["library.names=[atomic]"])
    fixed = peg_alignment.traces(only_atomic, [7], fix={"dyaw": 0.0, "dx": 0.5})[7]
    assert fixed and all(r["params"][0] == 0.5 and r["params"][3] == 0.0 for r in fixed)
    assert peg_alignment.entry_value("dyaw=0") == ("dyaw", 0.0)
    with pytest.raises(argparse.ArgumentTypeError, match="ENTRY=VALUE"):
        peg_alignment.entry_value("yaw=0")
    with pytest.raises(SystemExit, match="PegInsertion's"):
        peg_alignment.traces(lift, [7])
    door = door_latch.traces(smoke_run("door", tmp_path), [7, 8])
    assert sorted(door) == [7, 8] and all(door.values())
    for rows in door.values():
        assert all(r["success"] == (r["hinge"] > 0.3) for r in rows)
        assert all(0 <= r["dist"] < 1 and abs(r["latch"]) < 3.2 for r in rows)
        assert door_latch.summary(rows).startswith(f"{len(rows)} calls")
        table = probe_agent.call_table(rows, {"hinge": lambda r: f"{r['hinge']:+.3f}"}, 2)
        lines = table.splitlines()
        assert lines[:2] == ["| call | primitive | params | reward | hinge |", "|---" * 5 + "|"]
        shown = sorted(set(range(0, len(rows), 2)) | {len(rows) - 1})
        assert [int(line.split("|")[1]) for line in lines[2:]] == shown
        assert lines[-1].endswith(f"| {rows[-1]['hinge']:+.3f} |")
    with pytest.raises(SystemExit, match="Door's"):
        door_latch.traces(lift, [7])
    cleanup = cleanup_legs.traces(smoke_run("cleanup", tmp_path), [7, 8])
    assert sorted(cleanup) == [7, 8] and all(cleanup.values())
    near = cleanup_legs.JELLO_SUCCESS_DIST
    for rows in cleanup.values():
        assert all(r["success"] == (r["in_bin"] and r["jello"] < near) for r in rows)
        assert all(0.7 < r["spam_z"] < 1.5 and 0 <= r["jello"] < 1.5 for r in rows)
        assert all(r["in_bin"] <= (r["spam_to_bin"] < 0.2) for r in rows)
        assert cleanup_legs.summary(rows).startswith(f"{len(rows)} calls")
    assert cleanup_legs.legs(cleanup).startswith("at the end of 2 episodes: spam in the bin")
    with pytest.raises(SystemExit, match="Cleanup's"):
        cleanup_legs.traces(lift, [7])


def test_stack_grasp_probe_on_a_real_run(tmp_path: Path) -> None:
    """bench/stack_grasp.py on a real (short) Stack run: the reset's yaw is RESET_YAW,
    each episode's logged path is the one its summary
    precedes (as long as its atomic steps), a yaw error folds onto the cube's faces, and
    with --turn the plan's own grasp holds cube A (the counterfactual arms grasp what they
    name); without it every arm's call is made from the same reset. A run without logged
    poses is refused with the setting that logs them."""
    from maple_cli.envs.factory import build_env
    from maple_cli.logging.readers import iter_messages, read_episodes
    from maple_cli.runner import saved_spec

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import stack_grasp
    finally:
        sys.path.pop(0)
    assert stack_grasp.face_error(-0.3, 0.3) == pytest.approx(0.0, abs=1e-9)
    assert stack_grasp.face_error(-0.3 + math.pi / 4, 0.3) == pytest.approx(45.0)
    assert stack_grasp.face_error(-0.3 + math.pi / 2 + 0.1, 0.3) == pytest.approx(5.7296, 1e-4)
    with pytest.raises(SystemExit, match="atomic_poses true"):
        stack_grasp.training_grasps(smoke_run("stack", tmp_path / "no_poses"), 0, 0.0)
    run = smoke_run("stack", tmp_path, ["logging.atomic_poses=true"])
    env = build_env(saved_spec(run / "spec.yaml"))
    try:
        env.reset(3)
        assert env.ctrl.yaw() == pytest.approx(stack_grasp.RESET_YAW, abs=0.1)
    finally:
        env.close()
    steps = [e["atomic_steps"] for e in read_episodes(run, ("train",)).episodes]
    paths = [m.data["poses"] for _, m in iter_messages(run, {"/train/eef_path"})]
    assert steps and [len(p) for p in paths] == steps
    grasps = stack_grasp.training_grasps(run, 0, stack_grasp.RESET_YAW)
    assert grasps and all(turn >= 0 for turn, _, _ in grasps)
    assert stack_grasp.rotation_table(grasps, 0)[2].startswith("| turn (rad) |")
    turned = stack_grasp.trials(run, [7, 8], turned=True)
    assert [r["plan"]["held"] for r in turned] == [True, True]
    assert all(r["plan"]["finished"] for r in turned)
    plain = stack_grasp.trials(run, [7], turned=False)[0]
    assert plain["yaw_error"] == turned[0]["yaw_error"] and plain["ab"] == turned[0]["ab"]
    text = stack_grasp.report(turned)
    assert "| plan | 2/2 |" in "\n".join(text)


def test_param_slope_probe_on_a_real_run(tmp_path: Path) -> None:
    """bench/param_slope.py on a real (short) Lift run: a row per used parameter of every
    primitive, each slope the median of the per-state slopes a central finite difference of
    the critic gives, each Q profile the mean Q with that parameter set, each std (used and
    padded dimensions) the head's median Gaussian std; the reward bins count every stored
    call of the primitive once, oldest window first. An unknown primitive is refused naming
    the library, a parameter index past the padded width naming its range."""
    import numpy as np
    import torch

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import param_slope
        import probe_agent
    finally:
        sys.path.pop(0)
    run = smoke_run("lift", tmp_path)
    spec, agent, state = probe_agent.load_agent(run)
    out = param_slope.slopes(spec, agent, state, n=64)
    names = list(spec.library.names)
    grasp = names.index("grasp")
    assert [(r["primitive"], r["dim"]) for r in out["rows"] if r["primitive"] == "grasp"] == [
        ("grasp", j) for j in range(4)
    ]
    assert all(0.0 <= r["at_edge"] <= 1.0 and 0.5 <= r["slope_agree"] <= 1.0 for r in out["rows"])
    buf = state["buffer"]
    size = int(buf["size"])
    _, obs = probe_agent.newest(state, 64)
    with torch.no_grad():
        mean, log_std = agent._mean_log_std(agent.heads(obs))
        greedy = torch.tanh(mean)

        def q_with(j: int, value: torch.Tensor) -> torch.Tensor:
            x = greedy.clone()
            x[grasp, :, j] = value
            return agent.critic.all_primitives(obs, x, frozen=True).min(0).values[grasp]

        for r in (r for r in out["rows"] if r["primitive"] == "grasp"):
            j, h = r["dim"], 1e-4
            v = greedy[grasp, :, j]
            fd = (q_with(j, v + h) - q_with(j, v - h)) / (2 * h)
            assert r["slope_median"] == pytest.approx(float(fd.median()), rel=0.05, abs=1e-3)
            assert r["q_profile"][-1] == pytest.approx(float(q_with(j, torch.ones(1)).mean()))
            assert r["std_median"] == pytest.approx(float(log_std[grasp, :, j].exp().median()))
    pad = {r["primitive"]: r for r in out["padded"]}
    assert agent.d == 7 and "push" not in pad  # push uses all 7
    assert pad["grasp"]["dims"] == agent.d - 4
    assert pad["grasp"]["std_median"] == pytest.approx(float(log_std[grasp, :, 4:].exp().median()))
    windows = param_slope.reward_bins(spec, state, "grasp", 3)
    actions = np.asarray(buf["action"])[:size]
    assert windows[0]["transitions"][0] == 0 and windows[-1]["transitions"][1] == size
    assert sum(c["n"] for w in windows for c in w["bins"]) == int((actions == grasp).sum())
    assert all(w["calls"] == sum(c["n"] for c in w["bins"]) for w in windows)
    with pytest.raises(SystemExit, match="library: atomic"):
        param_slope.reward_bins(spec, state, "wipe", 0)
    with pytest.raises(SystemExit, match="DIM runs 0-"):
        param_slope.reward_bins(spec, state, "grasp", 99)


def test_release_offset_probe_on_a_real_run(tmp_path: Path, capsys) -> None:
    """bench/release_offset.py on a real (short) Stack run: one row per kept call that is
    not an episode's first, each distance the one between cube A and cube B as logged last
    before the previous call's message (found here by log time, not message order), the
    outcome table counting every training release once; a stage keeps only the calls whose
    reward before lies in it. On a hand-written log where cube A moves within calls, each
    distance is from where the previous call ended, an evaluation episode is kept apart from
    the training episode of the same number, and the aim is the position parameter less B.
    An unknown point and a folder without logs exit 2."""
    import numpy as np

    from maple_cli.logging.readers import iter_messages, read_calls

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import release_offset
    finally:
        sys.path.pop(0)
    run = smoke_run("stack", tmp_path, ["logging.atomic_poses=true"])
    rows = release_offset.call_offsets(run, "cubeA", "cubeB")
    calls = [c for c in read_calls(run) if c["call"] > 0 and not c.get("discard")]
    assert len(rows) == len(calls) > 0
    assert [(r["primitive"], r["after"]) for r in rows] == [
        (c["primitive"], c["task_reward"]) for c in calls
    ]
    points: dict[tuple[str, str], list[tuple[int, list[float]]]] = {}
    ends: dict[tuple, list[tuple[int, int]]] = {}
    for _, m in iter_messages(run):
        mode, _, kind = m.topic[1:].partition("/")
        if kind.startswith("objects/"):
            p = m.data["pose"]["position"]
            points.setdefault((mode, kind[8:]), []).append((m.log_time, [p["x"], p["y"], p["z"]]))
        elif kind == "call":
            key = (mode, m.data["epoch"] if mode == "eval" else 0, m.data["episode"])
            ends.setdefault(key, []).append((m.data["call"], m.log_time))

    def at(mode: str, name: str, t: int) -> np.ndarray:
        return np.array([p for s, p in points[(mode, name)] if s <= t][-1])

    for r, c in zip(rows, calls, strict=True):
        key = (c["mode"], c["epoch"] if c["mode"] == "eval" else 0, c["episode"])
        t_prev = dict(ends[key])[c["call"] - 1]
        d = at(c["mode"], "cubeA", t_prev) - at(c["mode"], "cubeB", t_prev)
        assert r["offset"] == pytest.approx(float(np.linalg.norm(d[:2])))
        assert r["height"] == pytest.approx(float(d[2]))
    releases = [r for r in rows if r["mode"] == "train" and r["primitive"] == "release"]
    table = release_offset.outcome_table(rows, "release", 0)
    assert sum(int(line.split("|")[2]) for line in table[4:]) == len(releases)
    staged = release_offset.at_stage(rows, (0.5, 9.0))
    assert staged == [r for r in rows if 0.5 <= r["before"] < 9.0]
    assert release_offset.main([str(run), "cubeA", "cubeB", "--after", "0"]) == 0
    assert release_offset.main([str(run), "cubeA", "nut"]) == 2
    assert "no point nut logged" in capsys.readouterr().err
    assert release_offset.main([str(tmp_path / "nowhere"), "cubeA", "cubeB"]) == 2

    # a hand-written log where cube A moves within calls: each call's distance is from
    # where the previous one ended; the evaluation episode (same number) is its own
    log = EpisodeLogger(tmp_path / "hand" / "episodes")
    log.open_segment(20)
    plan = [("grasp", [[0.1, 0, 0.82], [0.1, 0, 0.9]], 1.0), ("reach", [[0.06, 0, 0.9],
            [0.03, 0.04, 0.9]], 3.0), ("release", [[0.03, 0.04, 0.87]], 5.0)]  # fmt: skip
    t = 0.0
    for mode in ("train", "eval"):
        for call, (name, a_rows, reward) in enumerate(plan):
            t += 0.1 * len(a_rows)
            objects = {"cubeA": a_rows, "cubeB": [[0.0, 0.0, 0.825]] * len(a_rows)}
            info = {"primitive": name, "atomic_steps": len(a_rows), "task_reward": reward,
                    "task_success": reward == 5.0, "objects": objects}  # fmt: skip
            if name == "reach":
                info["params_world"] = {"pos": [0.03, 0.05, 0.875]}
            log.log_call(episode=0, call=call, mode=mode, info=info, params=[], reward=0.0,
                         sim_time=t)  # fmt: skip
        log.log_episode(episode=0, mode=mode, summary={"epoch": 20}, sim_time=t)
    log.close()
    hand = release_offset.call_offsets(tmp_path / "hand", "cubeA", "cubeB")
    got = [(r["mode"], r["primitive"], r["before"], r["offset"], r["height"], r["solved"])
           for r in hand]  # fmt: skip
    want = [("reach", 1.0, 0.1, 0.075, False), ("release", 3.0, 0.05, 0.075, True)]
    assert got == [(m, *w[:2], pytest.approx(w[2]), pytest.approx(w[3]), w[4])
                   for m in ("train", "eval") for w in want]  # fmt: skip
    assert [r["aim"] for r in hand] == [pytest.approx([0.03, 0.05, 0.05]), None] * 2
    aim = release_offset.aim_table(hand, "reach", 20)
    assert aim[4:] == ["| 20-39 | eval | 1 | +30 (0) | +50 (0) | +50 |",
                       "| 20-39 | train | 1 | +30 (0) | +50 (0) | +50 |"]  # fmt: skip


def test_grasp_hold_probe_on_real_lift() -> None:
    """bench/grasp_hold.py on real Lift: a grasp at the cube's centre lifts it with every
    library, one 6 cm off does not, one at the yaw range's edge does not finish. A bad seed
    range and an unknown point are refused."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import grasp_hold
    finally:
        sys.path.pop(0)
    spec = ROOT / "specs" / "lift.yaml"
    rows = {
        lib: grasp_hold.holds(spec, "cube", lib, [0.0, 0.06], [7, 8], 1.5708, False)
        for lib in ("default", "original")
    }
    for lib, (centre, off) in rows.items():
        assert (centre["finished"], centre["lifted"]) == (2, 2), lib
        assert off["lifted"] == 0, lib
    # at the yaw range's edge (~1.5 rad from the reset) the grasp does not finish in its cap
    (edge,) = grasp_hold.holds(spec, "cube", "default", [0.0], [7, 8], None, False, None, 1.0)
    assert edge["finished"] == 0 and edge["steps"] == 20
    assert grasp_hold.seed_range("7-9") == [7, 8, 9]
    with pytest.raises(argparse.ArgumentTypeError, match="FIRST-LAST"):
        grasp_hold.seed_range("9-7")
    with pytest.raises(SystemExit, match="not a point of this task"):
        grasp_hold.holds(spec, "cubeZ", "default", [0.0], [7], None, False)


def test_readme_shows_the_committed_tables_report() -> None:
    """The success table in the README is what `maple report bench/results/table --paper`
    prints from the committed records: a record added without re-pasting the table fails
    here (paste the table of `maple report bench/results/table --paper --format markdown`)."""
    from maple_cli.report.render import to_markdown

    runs, warnings = load_runs(ROOT / "bench/results/table")
    md = to_markdown(build_report(runs, ROOT / "bench/results/table", warnings, paper=True), [])
    lines = md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| Method"))
    end = lines.index("", start)
    table = "\n".join(lines[start:end])
    assert table.count("\n") >= 3
    assert table in (ROOT / "README.md").read_text(encoding="utf-8")


def test_forced_call_replays_the_greedy_episode_with_one_call_replaced(tmp_path: Path) -> None:
    """bench/forced_call.py on a real (short) Lift run: the forced episode makes the greedy
    one's calls up to call c, the forced primitive at c; both returns are the discounted
    per-call rewards from c (the greedy one recomputed here from its own episode); Q of
    the pick and of the forced primitive are the twin critics' min at the state before c.
    A misranking needs the forced call to return more and rank lower. An unknown primitive
    and a folder without a checkpoint exit 2."""

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import forced_call
        import probe_agent
    finally:
        sys.path.pop(0)
    assert forced_call.discounted([1.0, 2.0, 4.0], 0.5) == pytest.approx(3.0)
    run = smoke_run("lift", tmp_path)
    out = forced_call.forced_rows(run, "release", [0, 2], [500])
    gamma = out["gamma"]

    def row(env, agent, obs, a, x) -> dict:
        return {"q": probe_agent.greedy_q_at(agent, obs)}

    greedy = probe_agent.greedy_episodes(run, "Lift", [500], row)[500]
    assert [r["call"] for r in out["rows"]] == [0, 2]
    for r in out["rows"]:
        c, names = r["call"], out["names"]
        assert r["calls_pick"] == [g["primitive"] for g in greedy]
        assert r["calls_forced"][:c] == r["calls_pick"][:c] and r["calls_forced"][c] == "release"
        want = sum(gamma**i * g["reward"] for i, g in enumerate(greedy[c:]))
        assert r["g_pick"] == pytest.approx(want)
        assert r["q_pick"] == pytest.approx(greedy[c]["q"][names.index(r["pick"])], rel=1e-5)
        assert r["q_forced"] == pytest.approx(greedy[c]["q"][names.index("release")], rel=1e-5)
    hand = [
        {"seed": 1, "pick": "atomic", "q_pick": 5.0, "q_forced": 4.0, "g_pick": 1.0,
         "g_forced": 2.0, "solved_pick": False, "solved_forced": True},
        {"seed": 1, "pick": "grasp", "q_pick": 5.0, "q_forced": 6.0, "g_pick": 1.0,
         "g_forced": 2.0, "solved_pick": False, "solved_forced": False},
        {"seed": 2, "pick": "reach", "q_pick": 5.0, "q_forced": 4.0, "g_pick": 3.0,
         "g_forced": 2.0, "solved_pick": True, "solved_forced": False},
        {"seed": 3, "pick": "release", "q_pick": 5.0, "q_forced": 5.0, "g_pick": 3.0,
         "g_forced": 3.0, "solved_pick": False, "solved_forced": False},
    ]  # fmt: skip
    s = forced_call.summary(hand, "release")  # a release row is no state to compare...
    assert s["states"] == 3 and s["failed"] == 2 and s["rescued"] == 1  # ...but a failed seed
    assert s["forced_better"] == pytest.approx(2 / 3) and s["misranked"] == pytest.approx(1 / 3)
    assert s["bias_pick"] == pytest.approx(4.0) and s["bias_forced"] == pytest.approx(2.0)
    assert "misranked" in forced_call.render(run, "release", out)
    assert forced_call.main([str(run), "--primitive", "relese"]) == 2
    assert forced_call.main([str(tmp_path / "none"), "--primitive", "release"]) == 2


def test_pick_place_trace_walks_a_sketch_run_as_its_evaluation_did(tmp_path: Path) -> None:
    """bench/pick_place_trace.py on a real (short) PickPlaceBread run with a fixed sketch:
    replayed from its final evaluation's reset seed, the greedy walk calls the primitives
    the run's own final evaluation logged, in order (probe_agent's walk is the runner's);
    success holds exactly when the probe reads the loaf in its quadrant with the gripper
    beyond REACH_CLEAR (robosuite's test); the outcome classes on hand-made rows; a run of
    another task and a folder without a checkpoint are refused."""
    from test_runner import SHORT

    from maple_cli.cli import app
    from maple_cli.logging.readers import read_episodes

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import pick_place_trace as ppt
    finally:
        sys.path.pop(0)
    sketch = ["grasp", "reach", "release"]
    (tmp_path / "sketch.yaml").write_text(f"sketch: {sketch}\n")
    args = ["run", "specs/transfer/pick_place_bread.yaml", "--budget", "smoke", "--no-progress",
            "--runs-dir", str(tmp_path), "--sketch", str(tmp_path / "sketch.yaml")]  # fmt: skip
    for o in [*SHORT, "task.horizon=150"]:
        args += ["--set", o]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    run = tmp_path / "pick_place_bread" / "maple_sketch" / "seed_0"
    final = read_episodes(run, ["eval"]).episodes[-1]  # the final evaluation's one episode
    rows = ppt.traces(run, "PickPlaceBread", [final["seed"]])[final["seed"]]
    called = [r["primitive"] for r in rows]
    assert called[: len(final["sketch"])] == final["sketch"]
    assert len(called) - len(final["sketch"]) in (0, 1)  # a last call past the budget: not logged
    assert called[0] == "grasp" and "atomic" not in called[: called.index("release")]
    for row in rows:
        assert row["success"] == (row["in_quadrant"] and row["gripper"] > ppt.REACH_CLEAR)
        assert 0.7 < row["z"] < 1.5 and 0 <= row["gripper"] < 1.5
    assert ppt.outcome(rows) in ppt.CLASSES

    def rows_of(*states: tuple) -> list[dict]:
        keys = ("held", "in_quadrant", "gripper", "success")
        return [dict(zip(keys, s, strict=True)) for s in states]

    assert ppt.outcome(rows_of((0, 0, 0.3, 0), (0, 0, 0.3, 0))) == "never held"
    assert ppt.outcome(rows_of((0, 0, 0.1, 0), (1, 0, 0.0, 0), (0, 0, 0.1, 0))) == (
        "let go outside its quadrant"
    )
    assert ppt.outcome(rows_of((1, 0, 0.0, 0), (1, 1, 0.0, 0))) == "still held at the end"
    assert ppt.outcome(rows_of((1, 0, 0.0, 0), (0, 1, 0.03, 0))) == (
        "in place, gripper within reach"
    )
    assert ppt.outcome(rows_of((1, 0, 0.0, 0), (0, 1, 0.03, 1))) == "success"
    assert ppt.outcome(rows_of((1, 0, 0.0, 0), (0, 1, 0.2, 0))) == "other"
    lift = smoke_run("lift", tmp_path / "lift")
    with pytest.raises(SystemExit, match="PickPlace's"):
        ppt.main([str(lift)])
    (run / "checkpoints" / "latest.pt").unlink()
    assert ppt.main([str(run)]) == 2
