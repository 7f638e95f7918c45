"""Packaging: Ray is an extra (`maple-cli[ray]`, in `dev`), and `--backend ray` without it
says how to install it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

NO_RAY = """
import sys
sys.modules["ray"] = None  # Ray not installed: `import ray` raises ModuleNotFoundError
sys.argv = ["maple", *sys.argv[1:]]
from maple_cli.cli import main
main()
"""


def test_ray_is_an_extra_that_dev_includes() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not [d for d in project["dependencies"] if d.startswith("ray")]
    extras = project["optional-dependencies"]
    assert extras["ray"] == ["ray[default]>=2.9"]
    assert "maple-cli[ray]" in extras["dev"]


def test_backend_ray_without_ray_says_how_to_install_it(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    args = ["sweep", "specs/lift.yaml", "--baselines", "maple", "--seeds", "0",
            "--backend", "ray", "--runs-dir", str(runs)]  # fmt: skip
    res = subprocess.run(
        [sys.executable, "-c", NO_RAY, *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'maple-cli[ray]'" in lines[0], res.stderr
    assert lines[0].startswith("error: --backend ray needs Ray")
    assert not runs.exists() or not any(runs.iterdir())


def test_a_wheel_carries_the_shipped_yaml_and_runs_from_anywhere(tmp_path: Path) -> None:
    """A non-editable install has no checkout beside it: the wheel carries specs/ and
    primitives/ under maple_cli/data/ (setup.py), and the CLI finds them from another
    folder."""
    import zipfile

    wheels = tmp_path / "wheels"
    source = tmp_path / "source"  # a copy: building in the checkout would leave build/ there
    shutil.copytree(
        ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv*", "runs", "build", "*.egg-info")
    )
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(wheels), str(source)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (wheel,) = wheels.glob("maple_cli-*.whl")
    shipped = {n for n in zipfile.ZipFile(wheel).namelist() if n.startswith("maple_cli/data/")}
    expected = {
        f"maple_cli/data/{folder}/{f.relative_to(ROOT / folder).as_posix()}"
        for folder in ("specs", "primitives")
        for f in (ROOT / folder).rglob("*")
        if f.is_file()
    }
    assert shipped == expected
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
         str(wheel)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(site)}  # ahead of the checkout's editable install
    where = subprocess.run(
        [sys.executable, "-c", "import maple_cli.spec.loader as l; print(l.SPECS_DIR)"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=True,
    ).stdout.strip()  # fmt: skip
    assert Path(where) == site / "maple_cli" / "data" / "specs"
    res = subprocess.run(
        [sys.executable, "-m", "maple_cli", "validate", str(Path(where) / "lift.yaml")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "OK" in res.stdout
