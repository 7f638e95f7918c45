"""The experiment spec: every setting a researcher changes, validated by pydantic.

Defaults are the paper's values (maple_paper.tex, hyperparameter table) or the original
code's (shared/reference/maple_reference_notes.md); the field docstrings say which.
Every model forbids unknown keys so that a typo is an error, not a silently ignored setting.

Every number must be finite (`.nan`, `.inf` and floats that overflow, such as 1.0e+400, are
errors) and inside a range that can run:

- lengths, positions, offsets, thresholds and tolerances: at most `MAX_METRES` (10 m) in
  magnitude; angles (yaw_range, yaw_tol): within +-2 pi;
- an episode (task.horizon), a primitive's step cap and a phase's steps: at most
  `MAX_HORIZON` (100,000) atomic steps; task.control_freq: at most `MAX_CONTROL_FREQ`
  (500 Hz: robosuite's 2 ms physics step);
- epochs and step counts: at most `MAX_COUNT` (10^9); episodes: at most 10^6;
- agent.buffer_size: at most `MAX_BUFFER` (10^7 calls); learning rates: at most 1;
- agent.hidden_sizes: 1 to `MAX_LAYERS` (32) layers of 1 to `MAX_WIDTH` (65,536) units,
  and the networks' estimated memory (`network_bytes`: weights, gradients, Adam's moments,
  the target critics and one batch of activations, 4 bytes each) at most
  `MAX_NETWORK_BYTES` (8 GiB), checked before anything is allocated;
- task.observations: at least one key.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

MAX_METRES = 10.0
"""Largest magnitude of a length, position, offset, threshold or tolerance (metres)."""
MAX_ANGLE = 2 * math.pi
"""Largest magnitude of an angle (rad)."""
MAX_HORIZON = 100_000
"""Most atomic steps of an episode, of a primitive call and of a phase."""
MAX_CONTROL_FREQ = 500
"""Highest control frequency (Hz): robosuite steps physics every 2 ms, so a control step
shorter than that would not advance the simulation."""
MAX_COUNT = 10**9
"""Most epochs, steps or calls any counter may name."""
MAX_EPISODES = 10**6
"""Most episodes of one evaluation."""
MAX_BUFFER = 10**7
"""Largest replay buffer (primitive calls; ~4.5 GB at obs 50, d 8)."""
MAX_LAYERS = 32
"""Most hidden layers of a network."""
MAX_WIDTH = 65_536
"""Widest hidden layer."""
MAX_NETWORK_BYTES = 8 * 2**30
"""Largest estimated memory of the agent's networks (see `network_bytes`)."""
MAX_FACTOR = 1e6
"""Largest reward scale, penalty scale or score sharpness."""

Metres = Annotated[float, Field(ge=-MAX_METRES, le=MAX_METRES)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]
Vec3 = tuple[Metres, Metres, Metres]
Count = Annotated[int, Field(ge=0, le=MAX_COUNT)]
PositiveCount = Annotated[int, Field(ge=1, le=MAX_COUNT)]
Episodes = Annotated[int, Field(ge=1, le=MAX_EPISODES)]
Steps = Annotated[int, Field(gt=0, le=MAX_HORIZON)]
PositiveInt = Annotated[int, Field(gt=0, le=MAX_WIDTH)]
Tolerance = Annotated[float, Field(gt=0, le=MAX_METRES)]


class Strict(BaseModel):
    """Base model: unknown keys are errors; assignment re-validates."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


class Box(Strict):
    """An axis-aligned box in world coordinates (metres)."""

    low: Vec3
    """Minimum corner (x, y, z)."""
    high: Vec3
    """Maximum corner (x, y, z); every coordinate >= low's."""

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        for axis, (lo, hi) in enumerate(zip(self.low, self.high, strict=True)):
            if lo > hi:
                raise ValueError(f"low[{axis}]={lo} is greater than high[{axis}]={hi}")
        return self


class TaskSpec(Strict):
    """Which robosuite task to build and how to control it."""

    env: str
    """robosuite environment name (Lift, Door, ...) or one of ours (Cleanup, PegInsertion)."""
    module: str | None = None
    """Python module to import first, for a task of your own (e.g. my_lab.tasks): its
    robosuite environment class registers on import and needs a maple_points() method."""
    kwargs: dict[str, Any] = Field(default_factory=dict)
    """Extra keyword arguments for the environment's constructor (numbers in them must be
    finite)."""
    robot: str = "Panda"
    """robosuite robot name (the reference: Panda)."""
    controller: Literal["position_yaw", "position"] = "position_yaw"
    """position_yaw: atomic action [dx, dy, dz, dyaw, grip]; position: [dx, dy, dz, grip]
    (Door, Wipe), orientation held at its initial value."""
    control_freq: int = Field(10, gt=0, le=MAX_CONTROL_FREQ)
    """Control steps per simulated second (reference: 10 Hz)."""
    control_loop: Literal["fast", "exact", "robosuite"] = "fast"
    """fast: maple's lean substep loop (robosuite 1.5.2's OSC_POSE and gripper torques,
    computed with direct MuJoCo calls and Cholesky solves: within ~1e-14 of robosuite's;
    same physics); exact: the same loop with robosuite's own OSC maths (bit-identical
    states, 1.1-1.5x slower); robosuite: robosuite's own per-substep controller stack, to
    compare against."""
    horizon: int = Field(150, gt=0, le=MAX_HORIZON)
    """Episode budget in atomic steps (paper: 150, Wipe 300)."""
    reward_scale: float = Field(5.0, gt=0, le=MAX_FACTOR)
    """robosuite reward_scale: maximum per-step task reward (paper: 5)."""
    reward_shaping: bool = True
    """robosuite's dense (shaped) task reward, as the paper; False: its sparse reward."""
    initialization_noise: float = Field(0.02, ge=0, le=1)
    """Std of the Gaussian noise on the initial joint positions (robosuite default 0.02)."""
    gripper: bool = True
    """False for tasks whose gripper has no degree of freedom (Wipe): the atomic action then
    carries no grip entry."""
    observations: list[Annotated[str, Field(min_length=1)]] = Field(
        min_length=1,
        default_factory=lambda: [
            "robot0_eef_pos",
            "robot0_eef_quat",
            "robot0_gripper_qpos",
            "robot0_gripper_qvel",
            "object-state",
        ],
    )
    """Observation keys concatenated, in order, into the policy's state vector (at least
    one)."""

    @field_validator("kwargs")
    @classmethod
    def _finite_kwargs(cls, v: dict[str, Any]) -> dict[str, Any]:
        bad = _non_finite(v)
        if bad is not None:
            raise ValueError(f"{bad}: numbers must be finite (no .nan or .inf)")
        return v


def _non_finite(value: Any, path: str = "") -> str | None:
    """The dotted path of the first non-finite float inside value, else None."""
    if isinstance(value, float) and not math.isfinite(value):
        return path or "(value)"
    if isinstance(value, dict | list | tuple):
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for k, v in items:
            found = _non_finite(v, f"{path}.{k}" if path else str(k))
            if found is not None:
                return found
    return None


class WorkspaceSpec(Strict):
    """Where primitives may act; parameters in [-1, 1] map linearly through these bounds."""

    bounds: dict[str, Box] = Field(
        default_factory=lambda: {
            "reach": Box(low=(-0.30, -0.30, 0.80), high=(0.15, 0.30, 0.95)),
            "grasp": Box(low=(-0.30, -0.30, 0.80), high=(0.15, 0.30, 0.85)),
            "push": Box(low=(-0.30, -0.30, 0.80), high=(0.15, 0.30, 0.85)),
        }
    )
    """Named boxes that primitive parameters refer to (reference defaults, table-top)."""
    position_limits: Box = Box(low=(-0.30, -0.30, 0.75), high=(0.15, 0.30, 1.15))
    """The controller clips every absolute position goal to this box."""
    lift_height: Metres = 0.95
    """Height of the lift-hover-lower path of table-top reaching (metres, world z)."""
    yaw_range: tuple[Angle, Angle] = (-3.09, -0.05)
    """Yaw parameter -1..1 maps linearly onto this range: the gripper angle c of
    Rx(pi)·Rz(c) (world yaw = -c), in rad; 0 -> ~-pi/2, the reset pose."""

    @field_validator("yaw_range")
    @classmethod
    def _yaw_ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] > v[1]:
            raise ValueError(f"yaw_range low {v[0]} is greater than high {v[1]}")
        return v


class LibrarySpec(Strict):
    """The primitive library, in order; each name is a file primitives/<name>.yaml."""

    names: list[str]
    """Primitive names in library order (the task policy's categories)."""
    exclude: list[str] = Field(default_factory=list)
    """Names removed from `names` when the spec is resolved (used by the non_atomic
    baseline, so that it works for every task's library)."""
    dirs: list[str] = Field(default_factory=list)
    """Extra folders searched for primitive files before the package's primitives/
    (relative paths are relative to the spec file that sets them)."""

    @model_validator(mode="after")
    def _apply_exclude(self) -> LibrarySpec:
        if self.exclude:
            kept = [n for n in self.names if n not in set(self.exclude)]
            object.__setattr__(self, "names", kept)
            object.__setattr__(self, "exclude", [])
        if not self.names:
            raise ValueError("the library is empty: name at least one primitive")
        if len(set(self.names)) != len(self.names):
            raise ValueError("the library names a primitive twice")
        return self


class Keypoint(Strict):
    """A point of interest: a task object's position (plus offset) or a fixed point."""

    object: str | None = None
    """Name of something the task exposes (see `maple_cli.envs` keypoint names)."""
    point: Vec3 | None = None
    """A fixed world point, instead of an object."""
    offset: Vec3 = (0.0, 0.0, 0.0)
    """Added to the point, in world axes (metres)."""
    fix: tuple[Metres | None, Metres | None, Metres | None] = (None, None, None)
    """Axes set to a constant after the offset (e.g. a peg's xy at z 0.95)."""

    @model_validator(mode="after")
    def _one_source(self) -> Keypoint:
        if (self.object is None) == (self.point is None):
            raise ValueError("a keypoint names exactly one of `object` or `point`")
        return self


class AffordanceGroup(Strict):
    """Keypoints of one primitive group; `keypoints: none` means score 1, `[]` means 0."""

    keypoints: list[Keypoint] | Literal["none"] = "none"
    """Where the group's primitives should act; the score uses the nearest keypoint."""
    threshold: float | tuple[float, float, float] = 0.06
    """Box half-width around a keypoint inside which the score is 1 (scalar or per axis)."""

    @field_validator("threshold", mode="before")
    @classmethod
    def _scalar_or_three(cls, v: Any) -> Any:
        if isinstance(v, list | tuple):
            if len(v) != 3:
                raise ValueError(f"a per-axis threshold needs 3 values (x, y, z), got {len(v)}")
            vals = v
        elif isinstance(v, int | float) and not isinstance(v, bool):
            vals = [v]
        else:
            raise ValueError("expected a number or a list of 3 numbers")
        if any(
            not isinstance(x, int | float)
            or isinstance(x, bool)
            or not (0 <= x <= MAX_METRES)  # also false for NaN
            for x in vals
        ):
            raise ValueError(f"thresholds must be numbers from 0 to {MAX_METRES:g} (metres)")
        return v


class AffordanceSpec(Strict):
    """The affordance term: reward -= scale * (1 - score), score from the call's start."""

    scale: float = Field(15.0, ge=0, le=MAX_FACTOR)
    """Penalty factor in env reward units (reference aff_penalty_fac 15 = lambda 3 x
    reward_scale 5). 0 disables the term."""
    sharpness: float = Field(10.0, gt=0, le=MAX_FACTOR)
    """Score = 1 - tanh(sharpness * L1 distance outside the threshold box) (reference: 10)."""
    groups: dict[str, AffordanceGroup] = Field(default_factory=dict)
    """Per affordance group (reach, grasp, push, ...); every group a library primitive names
    must be listed (`keypoints: none` scores it 1), so that a typo is an error, not a 1."""


class EntropySchedule(Strict):
    """High entropy targets for the first epochs (paper: 600k atomic steps = 200 epochs)."""

    epochs: Count = 200
    """Epochs (from 0) with the high targets; 0 turns the schedule off."""
    task_factor: float = Field(0.97, ge=0, le=10)
    """Task-policy target = task_factor * log k while the schedule is on."""
    param_target: float = Field(0.0, ge=-1000, le=1000)
    """Parameter-policy target while the schedule is on."""


class SketchSpec(Strict):
    """A fixed task sketch (paper, "Task Sketch Transfer Experiments"): every episode walks
    `primitives` in order, calling each up to `repeats` times until a call's affordance
    score reaches `affordance_high`, then makes `atomic_calls` atomic calls, and ends. The
    task policy is bypassed; only the parameter heads, the critics and alpha_param learn.
    `maple run SPEC --sketch FILE_OR_RUN` fills `primitives` from a `maple sketch` result."""

    primitives: list[Annotated[str, Field(min_length=1, max_length=100)]] = Field(
        default_factory=list, max_length=MAX_HORIZON
    )
    """The sketch's primitives, by name (each must be in the library); empty: no sketch,
    the task policy chooses (MAPLE)."""
    repeats: int = Field(5, gt=0, le=MAX_HORIZON)
    """Most calls of each sketch primitive (paper: 5)."""
    affordance_high: float = Field(0.9, ge=0, le=1)
    """A call scoring at least this moves the walk on (a primitive without an affordance
    scores 1, so it is called once)."""
    atomic_calls: int = Field(10, ge=0, le=MAX_HORIZON)
    """Atomic calls after the sketch (paper: 10); they need `atomic` in the library."""


class DACSpec(Strict):
    """DAC + PPO (agent.method dac, the paper's options baseline). Defaults: the DAC
    authors' code (github.com/ShangtongZhang/DeepRL, branch DAC, template_jobs.py
    `a_squared_c_ppo_continuous`), which the MAPLE paper used with its hyperparameters."""

    options: int = Field(4, ge=1, le=64)
    """Number of options (DAC: 4)."""
    hidden_sizes: list[PositiveInt] = Field(
        default_factory=lambda: [64, 64], min_length=1, max_length=MAX_LAYERS
    )
    """Every body's hidden layers, ReLU (DAC: 64x64)."""
    lr: float = Field(3e-4, gt=0, le=1)
    """Adam learning rate (DAC: 3e-4)."""
    adam_eps: float = Field(1e-5, gt=0, le=1)
    """Adam epsilon (DAC: 1e-5)."""
    rollout: int = Field(2048, gt=0, le=MAX_BUFFER)
    """Atomic steps per PPO update (DAC: 2048)."""
    epochs: int = Field(5, gt=0, le=1000)
    """PPO passes over each rollout, per MDP (DAC: 5)."""
    minibatch: int = Field(64, gt=0, le=MAX_BUFFER)
    """PPO minibatch (DAC: 64)."""
    clip: float = Field(0.2, gt=0, le=1)
    """PPO ratio clip (DAC: 0.2)."""
    gae_lambda: float = Field(0.95, ge=0, le=1)
    """GAE lambda (DAC: 0.95); the discount is agent.gamma (DAC: 0.99)."""
    entropy_weight: float = Field(0.01, ge=0, le=MAX_FACTOR)
    """Weight of the high MDP's policy entropy (DAC: 0.01)."""
    grad_clip: float = Field(0.5, gt=0, le=MAX_FACTOR)
    """Gradient-norm clip (DAC: 0.5)."""


class AgentSpec(Strict):
    """Hierarchical SAC hyperparameters (paper Table of hyperparameters)."""

    method: Literal["maple", "flat", "open_loop", "dac"] = "maple"
    """maple: parameters conditioned on the primitive; flat: primitive and parameters sampled
    independently; open_loop: the task policy sees only the call index within the episode;
    dac: DAC + PPO options on the atomic action (agent.dac; the other agent fields but
    gamma do not apply)."""
    hidden_sizes: list[PositiveInt] = Field(
        default_factory=lambda: [256, 256], min_length=1, max_length=MAX_LAYERS
    )
    """Hidden layer widths of every network (policies and critics); their estimated memory
    must fit MAX_NETWORK_BYTES (checked with the library's size, see `network_bytes`)."""
    lr: float = Field(3e-5, gt=0, le=1)
    """Adam learning rate of all networks (and of both temperatures unless alpha_lr is set)."""
    alpha_lr: float | None = Field(None, gt=0, le=1)
    """Adam learning rate of the two log-temperatures; null means lr (paper). Short budgets
    need it higher than lr: log alpha moves about alpha_lr per step, so the paper's 3e-5
    takes ~100k steps to move alpha by e^3."""
    init_alpha: float = Field(1.0, gt=0, le=MAX_FACTOR)
    """Initial value of both temperatures (the reference: log alpha = 0, alpha = 1)."""
    batch_size: int = Field(1024, gt=0, le=MAX_EPISODES)
    """Transitions (primitive calls) per gradient step."""
    buffer_size: int = Field(1_000_000, gt=0, le=MAX_BUFFER)
    """Replay capacity in primitive calls, preallocated (~446 MB at 1e6, obs 50, d 8)."""
    tau: float = Field(1e-3, gt=0, le=1)
    """Polyak rate of the target critics, per gradient step."""
    gamma: float = Field(0.99, ge=0, le=1)
    """Discount per primitive call (not per atomic step), as the reference."""
    reward_scale: float = Field(1.0, gt=0, le=MAX_FACTOR)
    """Multiplier on the stored reward in the critic target (the env's own scale is
    task.reward_scale)."""
    task_entropy_factor: float = Field(0.5, ge=0, le=10)
    """Task-policy entropy target = factor * log k (paper 0.5; PegInsertion 0.375)."""
    param_entropy_target: float | None = Field(None, ge=-1000, le=1000)
    """Parameter-policy entropy target; null means -max_a d_a (paper)."""
    high_entropy: EntropySchedule = Field(default_factory=EntropySchedule)
    """The high-initial-entropy phase (paper: the first 200 epochs)."""
    dac: DACSpec = Field(default_factory=DACSpec)
    """DAC's settings (method dac only)."""
    sketch: SketchSpec = Field(default_factory=SketchSpec)
    """A fixed task sketch for transfer (off by default: the task policy chooses)."""
    backup_entropy: bool = True
    """Whether the critic target carries the entropy bonus (soft Q: the paper and original
    code). false: the target is r + gamma Q'(s', a', x') and the entropies act on the
    policies only (jaxrl's `backup_entropy`). The high-entropy phase drives alpha_task to
    ~17 and the bonus inflates Q to ~1000 per call; after the phase, gamma 0.99 and Polyak
    averaging need ~10^5 updates to wash that out, so a short budget's task policy ranks the
    primitives by the bonus's remnants (docs/cpu_budget.md)."""
    n_critics: int = Field(2, ge=2, le=10)
    """How many critics, each trained on the same target; the target, the policies and
    every probe take their min (2: the paper's twins). Not in the paper above 2: the min
    over more critics rates lower where they disagree, which is where a parameter head's
    chosen parameters find a critic's errors (Lan et al. 2020, Maxmin Q-learning; Stack's
    greedy picks sit above their returns, docs/cpu_budget.md round 50). Each critic adds
    its share of the update's cost."""
    critic_layer_norm: bool = False
    """Layer normalisation (no learned scale or shift) of every hidden layer of the critics,
    before its ReLU. Not in the paper (off): it bounds how far Q extrapolates to actions the
    buffer never holds, the usual cause of an off-policy critic's runaway (Ball et al.
    2023, RLPD; Nauman et al. 2024); docs/cpu_budget.md round 20."""
    mask_unused_params: bool = False
    """Zero the parameter entries a primitive does not use (those past its own size, padded
    to the library's largest) before the critics see them, and leave them out of its head's
    log-probability, whose entropy target becomes param target x d_a / d (the same per
    used entry). Not in the paper (off: its critic sees the padding): there a head is free
    to put its unused entries where the critic happens to rate them highest, and the task
    policy ranks the primitives by those errors; a release (no parameters) gets 7 such
    entries (docs/cpu_budget.md round 40). A shared head (the flat baseline) keeps its
    log-probability whole; its critics still see only the used entries."""
    clip_target: bool = False
    """Clip the critic's target at the largest return per-call rewards can have,
    reward_scale x task.reward_scale / (1 - gamma) (a call's task reward is its last atomic
    step's, at most task.reward_scale by robosuite's convention; the affordance term only
    lowers it). Not in the paper (off): a bound on overestimation without successes
    (docs/cpu_budget.md round 20). Wipe's completing step can exceed task.reward_scale."""
    logits_clamp: float = Field(10.0, gt=0, le=1000)
    """Task-policy logits are clamped to +-logits_clamp (reference: 10)."""
    logits_clamp_mode: Literal["absolute", "relative"] = "absolute"
    """absolute: each raw logit clamped to +-logits_clamp (the reference). relative: the
    logits less their largest, clamped below at -2 logits_clamp: the same floor on
    log pi_t, but the largest logits are never clamped, so the task network always gets a
    gradient. Not in the paper: an absolute clamp passes no gradient to a logit past it,
    and round 40's task network froze when every logit left it (docs/cpu_budget.md)."""
    log_std_bounds: tuple[
        Annotated[float, Field(ge=-50, le=10)], Annotated[float, Field(ge=-50, le=10)]
    ] = (-20.0, 2.0)
    """Clamp of the parameter heads' log std (reference: -20, 2), each within [-50, 10]."""

    @field_validator("log_std_bounds")
    @classmethod
    def _low_below_high(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise ValueError(f"log_std_bounds must be [low, high] with low < high, got {list(v)}")
        return v

    init_w: float = Field(1e-3, gt=0, le=10)
    """Uniform init range of the policies' last layers."""
    max_calls: int = Field(150, gt=0, le=MAX_HORIZON)
    """open_loop only: size of the call-index one-hot input (at most horizon calls)."""

    def entropy_targets(self, k: int, d: int, epoch: int) -> tuple[float, float]:
        """(task, parameter) entropy targets at `epoch` (0-based) for k primitives and a
        largest parameter size d: high while the schedule is on, then task_entropy_factor
        x log k and param_entropy_target (default -d, the paper's)."""
        param = -float(d) if self.param_entropy_target is None else self.param_entropy_target
        factor = self.task_entropy_factor
        if epoch < self.high_entropy.epochs:
            param, factor = self.high_entropy.param_target, self.high_entropy.task_factor
        return (factor * math.log(k) if k > 1 else 0.0), param


class DemoSpec(Strict):
    """Scripted-plan episodes in the warm-up: BEYOND THE PAPER, a labelled option (a run
    with them is `<baseline>_demos`; `maple run --demos PLAN`). The first `episodes`
    exploration episodes of the warm-up follow the plan (its calls as a policy would emit
    them) and fill the replay buffer like any other; the rest of the run is unchanged."""

    episodes: Count = 0
    """Plan episodes at the start of the warm-up (0: none, the paper)."""
    plan: str | None = Field(None, max_length=4096)
    """The plan file (a path; relative paths are relative to the file that set it)."""

    @model_validator(mode="after")
    def _plan_given(self) -> DemoSpec:
        if self.episodes and not self.plan:
            raise ValueError(f"episodes {self.episodes} needs a plan: set train.demos.plan")
        return self


class TrainSpec(Strict):
    """How long to train: epochs of exploration then gradient steps (Algorithm 1)."""

    epochs: PositiveCount = 1000
    """Training epochs (paper: 1000 x 3000 atomic steps)."""
    warmup_steps: Count = 30_000
    """Atomic steps collected with the initial policy before any gradient step."""
    expl_steps_per_epoch: PositiveCount = 3000
    """Atomic steps of exploration per epoch."""
    train_steps_per_epoch: Count = 1000
    """Gradient steps per epoch."""
    checkpoint_every: PositiveCount = 10
    """Epochs between checkpoints (one is always written at the end)."""
    demos: DemoSpec = Field(default_factory=DemoSpec)
    """Scripted-plan episodes in the warm-up (off: the paper; a labelled option)."""


class EvalSpec(Strict):
    """Evaluation with the deterministic policy (argmax primitive, tanh of the mean)."""

    every: PositiveCount = 10
    """Epochs between evaluations (paper: every 30k atomic steps = 10 epochs)."""
    episodes: Episodes = 20
    """Episodes of each periodic evaluation."""
    final_episodes: Episodes = 20
    """Episodes of the final evaluation, the figure the report tabulates."""


MAX_VIDEO_SIDE = 2048
"""Widest and tallest video frame (pixels)."""
VideoSide = Annotated[int, Field(ge=64, le=MAX_VIDEO_SIDE, multiple_of=16)]


class VideoSpec(Strict):
    """Evaluation videos: MP4s under the run folder's videos/, one frame per atomic step
    from robosuite's offscreen renderer (MUJOCO_GL=egl renders on a CPU), each frame
    labelled with the call and primitive it shows."""

    evaluations: Literal["none", "final", "all"] = "final"
    """Which evaluations are filmed: none, the final one (default), or every one."""
    episodes: Count = 1
    """Episodes filmed per filmed evaluation (the first ones of its fixed seeds; 0: none).
    A 256x256 frame costs ~80 ms here: one final episode of 150 steps is ~12 s."""
    width: VideoSide = 256
    """Frame width in pixels (a multiple of 16, which ffmpeg's encoder wants)."""
    height: VideoSide = 256
    """Frame height in pixels (a multiple of 16)."""
    camera: str = Field(default="agentview", min_length=1, max_length=100)
    """A camera of the robosuite task (every shipped task has agentview, frontview,
    birdview, sideview and the robot's robot0_eye_in_hand); checked when the task is built."""


class LoggingSpec(Strict):
    """What the runner writes besides metrics and checkpoints."""

    mcap: bool = True
    """Write episodes to MCAP files under the run folder's episodes/."""
    atomic_poses: bool = True
    """Log the end-effector (and object) pose at every atomic step."""
    train_episodes_every: Count = 1
    """Log every n-th exploration episode (0: none); evaluation episodes are always logged."""
    segment_epochs: PositiveCount = 1
    """Epochs per MCAP segment file (a kill loses at most the open segment)."""
    video: VideoSpec = Field(default_factory=VideoSpec)
    """Evaluation videos (`videos/`): the final evaluation's first episode by default."""


def _require_label(info: ValidationInfo, tag: str, what: str, option: str) -> None:
    """Options that change the method label their runs: the baseline must carry `_<tag>`
    (`maple run` sets it), so their numbers never sit in another method's row."""
    baseline = str(info.data.get("baseline", ""))
    if tag not in baseline.split("_")[1:]:
        raise ValueError(
            f"{tag}: {what} is labelled <baseline>_{tag} (baseline is '{baseline}'); use "
            f"`maple run SPEC {option}`, which sets both"
        )


class ExperimentSpec(Strict):
    """One (task, method, seed) experiment, fully resolved."""

    name: str
    """Short name; the run folder is runs/<name>/<baseline>/seed_<seed>/ (letters, digits,
    '_', '.', '-': no path separators)."""
    description: str = ""
    """Free text for people reading the spec; the code does not use it."""
    baseline: str = "maple"
    """Which baseline's overrides were applied (set by the loader)."""
    task: TaskSpec
    workspace: WorkspaceSpec = Field(default_factory=WorkspaceSpec)
    library: LibrarySpec
    affordances: AffordanceSpec = Field(default_factory=AffordanceSpec)
    agent: AgentSpec = Field(default_factory=AgentSpec)
    train: TrainSpec = Field(default_factory=TrainSpec)
    eval: EvalSpec = Field(default_factory=EvalSpec)
    logging: LoggingSpec = Field(default_factory=LoggingSpec)
    seed: int = Field(0, ge=0, lt=2**32)
    """Seeds Python, NumPy, torch and the evaluation episodes' task seeds."""
    device: Literal["cpu", "cuda", "auto"] = "auto"
    """Where the networks run; auto: cuda when torch sees a GPU, else cpu."""

    @field_validator("agent")
    @classmethod
    def _networks_fit(cls, agent: AgentSpec, info: ValidationInfo) -> AgentSpec:
        library = info.data.get("library")
        k = len(library.names) if library is not None else 1
        need = network_bytes(agent, k)
        if need > MAX_NETWORK_BYTES:
            raise ValueError(
                f"hidden_sizes {agent.hidden_sizes} with batch_size {agent.batch_size} and "
                f"{k} primitives need about {need / 2**30:,.1f} GiB for the networks, over "
                f"the limit of {MAX_NETWORK_BYTES / 2**30:g} GiB; use smaller layers"
            )
        return agent

    @field_validator("agent")
    @classmethod
    def _dac_on_one_primitive(cls, agent: AgentSpec, info: ValidationInfo) -> AgentSpec:
        library = info.data.get("library")
        if agent.method == "dac" and library is not None and len(library.names) != 1:
            raise ValueError(
                f"method dac: DAC runs on the atomic action alone, not a library of "
                f"{len(library.names)} primitives; use --baseline dac (library [atomic])"
            )
        return agent

    @field_validator("agent")
    @classmethod
    def _sketch_labelled(cls, agent: AgentSpec, info: ValidationInfo) -> AgentSpec:
        if agent.sketch.primitives:
            _require_label(info, "sketch", "a fixed-sketch run", "--sketch FILE_OR_RUN")
        return agent

    @field_validator("train")
    @classmethod
    def _demos_labelled(cls, train: TrainSpec, info: ValidationInfo) -> TrainSpec:
        if train.demos.episodes:
            _require_label(info, "demos", "a run with plan demonstrations", "--demos PLAN")
        return train

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}", v):
            raise ValueError(
                f"'{v}' is not usable as a folder name: use letters, digits, '_', '.', '-' "
                "(starting with a letter or digit, at most 100 characters)"
            )
        return v


class BaselineSpec(Strict):
    """A named set of overrides applied on top of a task spec (specs/baselines.yaml)."""

    description: str = ""
    overrides: dict[str, Any] = Field(default_factory=dict)


class BaselinesFile(Strict):
    baselines: dict[str, BaselineSpec]


class BudgetSpec(BaselineSpec):
    """A named training budget (specs/budgets.yaml): `overrides` for every baseline, then
    `baselines`' overrides for the baseline named (why: a setting such as agent.gamma is
    per call, and an atomic baseline's call is one atomic step where MAPLE's is 1-20)."""

    baselines: dict[str, dict[str, Any]] = Field(default_factory=dict)


class BudgetsFile(Strict):
    """Named training budgets (smoke, quick, cpu, paper) as overrides (specs/budgets.yaml)."""

    budgets: dict[str, BudgetSpec]


def network_params(
    agent: AgentSpec, k: int, obs_dim: int = 1, param_dim: int = 1
) -> tuple[int, int]:
    """(trainable, target) parameter counts of the agent's networks for k primitives: the
    task policy (when k > 1; its input is the call one-hot for `open_loop`), the parameter
    heads (k, or one shared for `flat`), the critics (agent.n_critics), and their target
    copies."""
    hidden = list(agent.hidden_sizes)

    def mlp(n_in: int, n_out: int) -> int:
        sizes = [n_in, *hidden, n_out]
        return sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True))

    task_in = agent.max_calls if agent.method == "open_loop" else obs_dim
    heads = 1 if agent.method == "flat" else k
    task = mlp(task_in, k) if k > 1 else 0
    critic = agent.n_critics * mlp(obs_dim + k + param_dim, 1)
    return task + heads * mlp(obs_dim, 2 * param_dim) + critic, critic


def network_bytes(agent: AgentSpec, k: int, obs_dim: int = 1, param_dim: int = 1) -> int:
    """The memory (bytes, float32) the agent's networks need for k primitives: every
    trainable weight with its gradient and Adam's two moments, the target critics, and the
    hidden activations of one batch (the critics evaluate every primitive) kept for the
    backward pass. With the default one-wide observation and parameters it is a lower
    bound, which is what a spec can be checked against before the task is built; this is
    the one rule for "can these networks be allocated"."""
    trainable, target = network_params(agent, k, obs_dim, param_dim)
    heads = 1 if agent.method == "flat" else k
    critics = agent.n_critics * k
    rows = agent.batch_size * sum(agent.hidden_sizes) * (critics + heads + (1 if k > 1 else 0))
    return 4 * (4 * trainable + target + 2 * rows)
