"""The shipped YAML is found after a non-editable install, where no checkout lies beside the
package: a wheel carries specs/ and primitives/ as package data under maple_cli/data/."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys
from pathlib import Path
import maple_cli
from maple_cli.spec.loader import PRIMITIVES_DIR, SPECS_DIR, load_library, load_spec
spec = load_spec(sys.argv[1], baseline="atomic", budget="smoke")
print(json.dumps({
    "package": maple_cli.__file__,
    "specs": str(SPECS_DIR),
    "primitives": str(PRIMITIVES_DIR),
    "library": [p.name for p in load_library(spec)],
    "epochs": spec.train.epochs,
}))
"""


def test_shipped_yaml_is_found_in_a_wheel_layout(tmp_path: Path) -> None:
    """A copy of the package laid out as a wheel installs it (no specs/ beside it): a user's
    spec that extends a shipped one resolves its parent, the baselines and budgets, and its
    primitives from the package data."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "maple_cli", site / "maple_cli", ignore=shutil.ignore_patterns("*.pyc"))
    shutil.copytree(ROOT / "specs", site / "maple_cli" / "data" / "specs")
    shutil.copytree(ROOT / "primitives", site / "maple_cli" / "data" / "primitives")
    user = tmp_path / "work"
    user.mkdir()
    (user / "mine.yaml").write_text("extends: lift.yaml\nname: mine\n")
    env = {**os.environ, "PYTHONPATH": str(site)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(user / "mine.yaml")],
        cwd=user,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    import json

    got = json.loads(out.stdout)
    assert Path(got["package"]).is_relative_to(site), got  # the copy, not the checkout
    assert got["specs"] == str(site / "maple_cli" / "data" / "specs")
    assert got["primitives"] == str(site / "maple_cli" / "data" / "primitives")
    assert got["library"] == ["atomic"]  # the atomic baseline, from the packaged baselines
    assert got["epochs"] == 1  # the smoke budget, from the packaged budgets.yaml


def test_package_data_first_then_the_checkout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from maple_cli.spec import loader

    monkeypatch.setattr(loader, "PACKAGE_DATA", tmp_path / "data")
    monkeypatch.setattr(loader, "PROJECT_ROOT", tmp_path / "checkout")
    assert loader.shipped_dir("specs") == tmp_path / "checkout" / "specs"
    (tmp_path / "data" / "specs").mkdir(parents=True)
    assert loader.shipped_dir("specs") == tmp_path / "data" / "specs"
    assert loader.shipped_dir("primitives") == tmp_path / "checkout" / "primitives"


def test_extends_falls_back_to_the_shipped_specs(tmp_path: Path) -> None:
    """`extends: lift.yaml` from a folder of one's own finds the shipped lift.yaml."""
    from maple_cli.spec.loader import load_spec

    (tmp_path / "mine.yaml").write_text("extends: lift.yaml\nname: mine\ntask: {horizon: 77}\n")
    spec = load_spec(tmp_path / "mine.yaml")
    assert (spec.name, spec.task.env, spec.task.horizon) == ("mine", "Lift", 77)
