"""Every number a user writes is finite and in a range that can run; sizes are checked
against the memory rule before anything is allocated. Each case is located in the file."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from maple_cli.spec import SpecError
from maple_cli.spec.loader import load_primitive, load_spec
from maple_cli.spec.schema import (
    MAX_NETWORK_BYTES,
    AgentSpec,
    ExperimentSpec,
    network_bytes,
    network_params,
)

ROOT = Path(__file__).resolve().parents[1]
LIFT = ROOT / "specs" / "lift.yaml"

# (YAML under the spec, expected "LINE:COL: field" of the first error, part of its message)
BAD_NUMBERS = {
    "horizon_huge": ("task:\n  horizon: 10000000000\n", "3:3: task.horizon", "less than or equal"),
    "horizon_float_huge": ("task:\n  horizon: 1.0e+30\n", "3:3: task.horizon", "as an integer"),
    "control_freq": ("task:\n  control_freq: 1000\n", "3:3: task.control_freq", "500"),
    "observations_empty": ("task:\n  observations: []\n", "3:3: task.observations", "at least 1"),
    "observation_blank": (
        "task:\n  observations: ['']\n",
        "3:18: task.observations.0",
        "at least 1 character",
    ),
    "kwargs_nan": ("task:\n  kwargs: {x: [1, .nan]}\n", "3:3: task.kwargs", "x.1: numbers must"),
    "noise_inf": (
        "task:\n  initialization_noise: .inf\n",
        "3:3: task.initialization_noise",
        "finite",
    ),
    "bounds_nan": (
        "workspace:\n  bounds:\n    reach: {low: [.nan, 0, 0.8], high: [0.1, 0.3, 0.9]}\n",
        "4:19: workspace.bounds.reach.low.0",
        "finite",
    ),
    "bounds_far": (
        "workspace:\n  bounds:\n    reach: {low: [-1e3, 0, 0.8], high: [0.1, 0.3, 0.9]}\n",
        "4:19: workspace.bounds.reach.low.0",
        "greater than or equal to -10",
    ),
    "position_limits_inf": (
        "workspace:\n  position_limits: {low: [0, 0, 0], high: [.inf, 1, 1]}\n",
        "3:44: workspace.position_limits.high.0",
        "finite",
    ),
    "lift_height_nan": (
        "workspace:\n  lift_height: .nan\n",
        "3:3: workspace.lift_height",
        "finite",
    ),
    "yaw_range_nan": (
        "workspace:\n  yaw_range: [.nan, 0]\n",
        "3:15: workspace.yaw_range.0",
        "finite",
    ),
    "yaw_range_wide": (
        "workspace:\n  yaw_range: [-100, 0]\n",
        "3:15: workspace.yaw_range.0",
        "greater than or equal to -6.28",
    ),
    "threshold_nan": (
        "affordances:\n  groups:\n    push: {threshold: .nan}\n",
        "4:12: affordances.groups.push.threshold",
        "from 0 to 10",
    ),
    "threshold_axis_inf": (
        "affordances:\n  groups:\n    push: {threshold: [0.1, .inf, 0.1]}\n",
        "4:12: affordances.groups.push.threshold",
        "from 0 to 10",
    ),
    "keypoint_offset_nan": (
        "affordances:\n  groups:\n    push:\n"
        "      keypoints: [{object: cube, offset: [0, .nan, 0]}]\n",
        "5:46: affordances.groups.push.keypoints.0.offset.1",
        "finite",
    ),
    "keypoint_fix_inf": (
        "affordances:\n  groups:\n    push:\n"
        "      keypoints: [{object: cube, fix: [null, null, .inf]}]\n",
        "5:52: affordances.groups.push.keypoints.0.fix.2",
        "finite",
    ),
    "affordance_scale_inf": ("affordances:\n  scale: .inf\n", "3:3: affordances.scale", "finite"),
    "sharpness_nan": ("affordances:\n  sharpness: .nan\n", "3:3: affordances.sharpness", "finite"),
    "lr_big": ("agent:\n  lr: 10\n", "3:3: agent.lr", "less than or equal to 1"),
    "gamma_nan": ("agent:\n  gamma: .nan\n", "3:3: agent.gamma", "finite"),
    "tau_nan": ("agent:\n  tau: .nan\n", "3:3: agent.tau", "finite"),
    "init_alpha_inf": ("agent:\n  init_alpha: .inf\n", "3:3: agent.init_alpha", "finite"),
    "entropy_target_nan": (
        "agent:\n  param_entropy_target: .nan\n",
        "3:3: agent.param_entropy_target",
        "finite",
    ),
    "task_factor_nan": (
        "agent:\n  high_entropy: {task_factor: .nan}\n",
        "3:18: agent.high_entropy.task_factor",
        "finite",
    ),
    "log_std_huge": (
        "agent:\n  log_std_bounds: [-20, 1.0e+300]\n",
        "3:25: agent.log_std_bounds.1",
        "less than or equal to 10",
    ),
    "init_w_inf": ("agent:\n  init_w: .inf\n", "3:3: agent.init_w", "finite"),
    "buffer_huge": (
        "agent:\n  buffer_size: 1000000000000\n",
        "3:3: agent.buffer_size",
        "less than or equal to 10000000",
    ),
    "hidden_too_many": (
        "agent:\n  hidden_sizes: [" + ", ".join(["8"] * 33) + "]\n",
        "3:3:",
        "at most 32 items",
    ),
    "hidden_wide": (
        "agent:\n  hidden_sizes: [1000000]\n",
        "3:18: agent.hidden_sizes.0",
        "less than or equal to 65536",
    ),
    "hidden_memory": (
        "agent:\n  hidden_sizes: [16384, 16384]\n",
        "2:1: agent",
        "GiB for the networks, over the limit of 8 GiB",
    ),
    "epochs_huge": (
        "train:\n  epochs: 1000000000000000000000000000000\n",
        "3:3: train.epochs",
        "less than or equal to 1000000000",
    ),
    "warmup_huge": (
        "train:\n  warmup_steps: 10000000000000\n",
        "3:3: train.warmup_steps",
        "less than or equal to 1000000000",
    ),
    "episodes_huge": (
        "eval:\n  episodes: 10000000000\n",
        "3:3: eval.episodes",
        "less than or equal to 1000000",
    ),
    "schedule_huge": (
        "agent:\n  high_entropy: {epochs: 10000000000}\n",
        "3:18: agent.high_entropy.epochs",
        "less than or equal to 1000000000",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_NUMBERS))
def test_numbers_out_of_range_are_located(case: str, tmp_path: Path) -> None:
    text, where, message = BAD_NUMBERS[case]
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {LIFT}\n{text}")
    with pytest.raises(SpecError) as info:
        load_spec(bad)
    first = info.value.errors[0]
    assert first.startswith(f"{bad}:{where}"), info.value.errors
    assert message in first, first


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("task.horizon=.inf", "task.horizon"),
        ("workspace.lift_height=.nan", "workspace.lift_height"),
        ("agent.lr=.nan", "agent.lr"),
        ("task.observations=[]", "task.observations"),
        ("agent.hidden_sizes=[65536, 65536]", "agent"),
    ],
)
def test_bad_numbers_from_set_name_the_field(override: str, field: str) -> None:
    with pytest.raises(SpecError) as info:
        load_spec(LIFT, overrides=[override])
    assert info.value.errors[0].startswith(f"--set {override}: {field}: "), info.value.errors


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("tol: 0.02", "tol: .nan", "program.0.tol"),
        ("step_cap: 15", "step_cap: 1000000000", "step_cap"),
    ],
)
def test_primitive_numbers_are_bounded(tmp_path: Path, old: str, new: str, field: str) -> None:
    text = (ROOT / "primitives" / "reach.yaml").read_text()
    assert old in text
    bad = tmp_path / "reach.yaml"
    bad.write_text(text.replace(old, new))
    with pytest.raises(SpecError) as info:
        load_primitive(bad)
    assert re.match(rf"{bad}:\d+:\d+: {re.escape(field)}: ", info.value.errors[0]), info.value


def test_primitive_delta_scale_must_be_finite(tmp_path: Path) -> None:
    text = (ROOT / "primitives" / "push.yaml").read_text()
    assert "scale: [" in text
    bad = tmp_path / "push.yaml"
    bad.write_text(re.sub(r"scale: \[[^]]*\]", "scale: [.inf, 0.25, 0.05]", text, count=1))
    with pytest.raises(SpecError, match=r"push\.yaml:\d+:\d+: params\.\d+\.scale\.0: .*finite"):
        load_primitive(bad)


def test_limits_leave_the_shipped_values_and_their_neighbours_alone() -> None:
    """The caps are generous: the paper's values pass, and so do 10x larger ones."""
    spec = load_spec(
        LIFT,
        overrides=[
            "task.horizon=3000",
            "agent.hidden_sizes=[2048, 2048, 2048]",
            "agent.buffer_size=10000000",
            "train.epochs=10000",
            "task.control_freq=500",
        ],
    )
    assert spec.task.horizon == 3000


def test_network_params_match_the_agent() -> None:
    """The memory rule counts exactly the weights the agent allocates (every variant)."""
    import torch

    from maple_cli.agents.sac import Agent

    for method, n in (("maple", 2), ("flat", 2), ("open_loop", 2), ("maple", 5)):
        for k in (1, 4):
            agent_spec = AgentSpec(method=method, hidden_sizes=[16, 8], max_calls=7, n_critics=n)
            agent = Agent(11, [3] * k, agent_spec, device=torch.device("cpu"), seed=0)
            nets = [n for n in (agent.task, agent.heads, agent.critic) if n is not None]
            trainable = sum(p.numel() for n in nets for p in n.parameters())
            target = sum(p.numel() for p in agent.target.parameters())
            assert network_params(agent_spec, k, obs_dim=11, param_dim=3) == (trainable, target)


def test_network_bytes_is_the_rule_the_spec_applies() -> None:
    """A spec is refused exactly when network_bytes passes the cap (no allocation needed)."""
    base = load_spec(LIFT).model_dump()
    k = len(base["library"]["names"])
    fits, too_big = None, None
    for width in range(1024, 32768, 512):
        agent = AgentSpec(**{**base["agent"], "hidden_sizes": [width, width]})
        if network_bytes(agent, k) <= MAX_NETWORK_BYTES:
            fits = width
        else:
            too_big = width
            break
    assert fits is not None and too_big is not None
    ExperimentSpec.model_validate({**base, "agent": {**base["agent"], "hidden_sizes": [fits] * 2}})
    with pytest.raises(ValueError, match="over the limit of 8 GiB"):
        ExperimentSpec.model_validate(
            {**base, "agent": {**base["agent"], "hidden_sizes": [too_big] * 2}}
        )


@pytest.mark.parametrize(
    "module",
    [
        "maple_cli.spec",
        "maple_cli.spec.errors",
        "maple_cli.spec.reader",
        "maple_cli.spec.schema",
        "maple_cli.spec.primitive",
        "maple_cli.spec.loader",
    ],
)
def test_every_spec_module_imports_alone(module: str) -> None:
    out = subprocess.run(
        [sys.executable, "-c", f"import {module}"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr


def test_spec_error_has_one_home() -> None:
    import maple_cli.spec as spec_pkg
    from maple_cli.spec import errors, loader, reader

    assert spec_pkg.SpecError is errors.SpecError is loader.SpecError is reader.SpecError
    assert spec_pkg.Mark is errors.Mark is loader.Mark
    assert errors.SpecError.__module__ == "maple_cli.spec.errors"
