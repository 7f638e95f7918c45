"""Task-sketch transfer: the fixed-sketch walk, `maple run --sketch FILE_OR_RUN` on real
PickPlaceBread, and its refusals (the losses are checked in test_losses.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from test_report import make_run
from typer.testing import CliRunner

from maple_cli.agents.sketch import SketchWalk
from maple_cli.cli import app
from maple_cli.spec import SpecError
from maple_cli.spec.schema import SketchSpec

NAMES = ["atomic", "grasp", "reach", "push", "release"]
BREAD = "specs/transfer/pick_place_bread.yaml"


def runs(names: list[str]) -> list[str]:
    """`names` with each run of equal consecutive names as one."""
    return [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]


def calls(walk: SketchWalk, scores: list[float]) -> list[str]:
    """The primitives the walk makes, fed `scores` as the calls' affordance (then 1.0)."""
    walk.reset()
    out, i = [], 0
    while (a := walk.current()) is not None:
        out.append(NAMES[a])
        walk.advance(scores[i] if i < len(scores) else 1.0)
        i += 1
    return out


def test_walk_repeats_until_the_affordance_is_high_then_atomic_calls() -> None:
    spec = SketchSpec(primitives=["grasp", "reach", "release"], repeats=3, atomic_calls=2)
    walk = SketchWalk(spec, NAMES)
    # grasp scores 0.2 then 0.95 (moves on); reach never scores high (3 tries); release 1
    got = calls(walk, [0.2, 0.95, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0])
    assert got == ["grasp", "grasp", "reach", "reach", "reach", "release", "atomic", "atomic"]
    assert calls(walk, []) == ["grasp", "reach", "release", "atomic", "atomic"]  # reset works


def test_each_entry_is_a_step_of_the_walk() -> None:
    """Repeats included: a source's reach x3 walks three reaches, each called until its
    affordance is high (so at least once), not one."""
    walk = SketchWalk(SketchSpec(primitives=["grasp", "reach", "reach", "release"],
                                 atomic_calls=1), NAMES)  # fmt: skip
    got = calls(walk, [0.95, 1.0, 1.0, 1.0, 1.0])
    assert got == ["grasp", "reach", "reach", "release", "atomic"]


@settings(max_examples=200, deadline=None)
@given(
    sketch=st.lists(st.sampled_from(NAMES), min_size=1, max_size=6),
    repeats=st.integers(1, 5),
    atomic=st.integers(0, 4),
    scores=st.lists(st.floats(0, 1), max_size=40),
)
def test_walk_follows_the_sketch_in_order(sketch, repeats, atomic, scores) -> None:
    spec = SketchSpec(primitives=sketch, repeats=repeats, atomic_calls=atomic)
    got = calls(SketchWalk(spec, NAMES), scores)
    steps = list(sketch)
    assert len(steps) + atomic <= len(got) <= len(steps) * repeats + atomic
    assert got[len(got) - atomic :] == ["atomic"] * atomic
    # each step called 1..repeats times, in order: runs of equal names are the sketch's
    assert runs(got[: len(got) - atomic]) == runs(steps)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (SketchSpec(primitives=["grasp", "lift"]), "'lift' not in the library"),
        (SketchSpec(primitives=["grasp"], atomic_calls=3), "need 'atomic' in the library"),
    ],
)
def test_walk_refuses_what_the_library_lacks(spec: SketchSpec, message: str) -> None:
    with pytest.raises(SpecError, match=message):
        SketchWalk(spec, [n for n in NAMES if n != "atomic" or "need" not in message])


def maple(*args: str):
    return CliRunner().invoke(app, list(args))


def test_bread_with_the_cans_sketch_walks_it(tmp_path: Path) -> None:
    """The paper's transfer: PickPlaceCan's sketch {grasp, reach, release} on PickPlaceBread."""
    sketch = tmp_path / "can.json"
    sketch.write_text(json.dumps({"sketch": ["grasp", "grasp", "reach", "release"]}))
    r = maple("run", BREAD, "--budget", "smoke", "--sketch", str(sketch), "--runs-dir",
              str(tmp_path / "runs"), "--no-progress", "--json")  # fmt: skip
    assert r.exit_code == 0, r.output
    run = tmp_path / "runs" / "pick_place_bread" / "maple_sketch" / "seed_0"
    assert json.loads(r.stdout)["run_folder"] == str(run)
    spec = yaml.safe_load((run / "spec.yaml").read_text())
    assert spec["baseline"] == "maple_sketch"
    assert spec["agent"]["sketch"]["primitives"] == ["grasp", "grasp", "reach", "release"]
    for episode in json.loads((run / "final.json").read_text())["sketches"]:
        steps = runs(episode)
        assert steps[: len(steps) - 1] == ["grasp", "reach", "release"][: len(steps) - 1]
        assert len(episode) <= 4 * 5 + 10 and episode[:2] == ["grasp", "grasp"]
    # a second time with the same sketch resumes the same folder (same spec): finished
    r = maple("run", BREAD, "--budget", "smoke", "--sketch", str(sketch), "--runs-dir",
              str(tmp_path / "runs"), "--resume", "--no-progress")  # fmt: skip
    assert r.exit_code == 0 and "already finished" in r.stderr, r.output


def test_sketch_from_a_run_folder_is_its_medoid(tmp_path: Path) -> None:
    from maple_cli.cli.run import read_sketch

    sk = [["grasp", "reach", "release"], ["grasp", "reach"], ["grasp", "reach", "release"]]
    run = make_run(tmp_path / "runs", "can", "PickPlaceCan", "maple", 0, success=1.0,
                   curve=[1.0], sketches=sk, successes=[True, True, True])  # fmt: skip
    assert read_sketch(run) == ["grasp", "reach", "release"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file or run folder"),
        ("[grasp, [reach]]", "give a list of primitive names"),
        ("{sketch: []}", "give a list of primitive names"),
        ("[grasp, reach", "--sketch"),
        ('["grasp", "lift"]', "agent.sketch.primitives: 'lift' not in the library"),
    ],
)
def test_bad_sketches_are_one_line_errors(tmp_path: Path, content: str | None, message) -> None:
    path = tmp_path / "sketch.yaml"
    if content is not None:
        path.write_text(content)
    runs = tmp_path / "runs"
    r = maple("run", "specs/lift.yaml", "--budget", "smoke", "--sketch", str(path),
              "--runs-dir", str(runs), "--no-progress")  # fmt: skip
    assert r.exit_code == 2 and message in r.stderr, r.output
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.output
    assert not runs.exists()


def test_a_run_without_a_solved_episode_gives_no_sketch(tmp_path: Path) -> None:
    run = make_run(tmp_path / "runs", "can", "PickPlaceCan", "maple", 0, success=0.0,
                   curve=[1.0], sketches=[["push"]], successes=[False])  # fmt: skip
    r = maple("run", BREAD, "--budget", "smoke", "--sketch", str(run), "--runs-dir",
              str(tmp_path / "out"), "--no-progress")  # fmt: skip
    assert r.exit_code == 2 and "no solved episode" in r.stderr, r.output


def test_the_shipped_sketches_read() -> None:
    """The paper's sketch; the one taken from the table's PickPlaceCan MAPLE seed 1 is what
    `--sketch` reads from that committed record (its medoid); its one-grasp variant is it
    with the repeated grasp as one entry."""
    from maple_cli.cli.run import read_sketch

    root = Path(__file__).resolve().parents[1]
    sketches = root / "specs/transfer/sketches"
    assert read_sketch(sketches / "pick_place_can_paper.yaml") == ["grasp", "reach", "release"]
    table = read_sketch(sketches / "pick_place_can_table_s1.yaml")
    assert table == read_sketch(root / "bench/results/table/pick_place_can/maple/seed_1")
    assert table[:2] == ["grasp", "grasp"]
    assert read_sketch(sketches / "pick_place_can_table_s1_one_grasp.yaml") == table[1:]
