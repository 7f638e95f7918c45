"""The training loop of Algorithm 1: warm-up, epochs of (explore, train), evaluate, checkpoint.

One replay transition per primitive call; the discount is per call (the agent's gamma). An
episode ends only when its atomic-step budget is spent (PrimitiveEnv's `done` is
`steps_used >= horizon`; no task ends an episode on success or failure): that is a time
limit, not a terminal state, so every stored transition is non-terminal and the SAC target
bootstraps through the last call of an episode (the one exception: a fixed task sketch,
agent.sketch, whose walk's end is terminal). A call whose info says `discard` (it
overran the budget) is not stored and ends the episode. Exploration episodes never cross
an epoch boundary: an epoch collects whole episodes until it has
`train.expl_steps_per_epoch` atomic steps, so a checkpoint never has to hold a simulator
mid-episode.

Every place where the loop may stop (between episodes, between gradient steps) is a safe
point: a stop request (Ctrl-C) writes a checkpoint there, and `resume` continues from it
with every counter, RNG state, the buffer and the agent as they were. Evaluation rounds are
not split: one interrupted is redone.

Videos (`logging.video`) film the first episodes of the chosen evaluations into
`videos/`, when the runner built its own environment (one passed in is filmed only if it
has robosuite's offscreen renderer); rendering reads the simulation and never steps it, so
a filmed evaluation is the same as an unfilmed one.
"""

from __future__ import annotations

import math
import os
import pickle
import random
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from maple_cli import run_folder as rf
from maple_cli.agents.buffer import NO_NEXT_ACTION
from maple_cli.agents.sketch import SketchWalk
from maple_cli.logging.mcap_log import EpisodeLogger
from maple_cli.logging.video import Recorder, camera_names, write_mp4
from maple_cli.run_folder import RunFolderError, read_run_file
from maple_cli.spec.reader import YamlProblem, parse_yaml
from maple_cli.spec.schema import ExperimentSpec

ProgressFn = Callable[[dict[str, Any]], None]


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RunFolderError("device: cuda was asked for but no CUDA GPU is visible; use cpu")
    return torch.device(name)


def saved_spec(path: Path) -> ExperimentSpec:
    """The spec a run folder was started with; RunFolderError names the file if damaged."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise rf.unreadable(path, e) from None
    try:
        data, _, _ = parse_yaml(text, str(path))  # the reader's limits hold on resume too
        return ExperimentSpec.model_validate(data)
    except YamlProblem as e:
        raise rf.damaged(path, f"YAML at {e}") from None
    except ValueError as e:  # pydantic's ValidationError is a ValueError
        raise rf.damaged(path, rf.short_reason(e)) from None


def resume_diff(saved: ExperimentSpec, new: ExperimentSpec) -> list[str]:
    """Fields that differ between the saved and the asked-for spec (train.epochs may grow)."""
    a, b = saved.model_dump(mode="json"), new.model_dump(mode="json")
    diffs: list[str] = []

    def walk(x: Any, y: Any, path: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for k in sorted(set(x) | set(y)):
                walk(x.get(k), y.get(k), f"{path}.{k}" if path else k)
        elif x != y and path not in ("train.epochs", "device"):
            diffs.append(f"{path}: run has {x!r}, asked {y!r}")

    walk(a, b, "")
    return diffs


@dataclass
class EpisodeResult:
    calls: int = 0
    atomic_steps: int = 0
    task_reward: float = 0.0
    ret: float = 0.0
    sketch: list[str] = field(default_factory=list)
    call_steps: list[int] = field(default_factory=list)
    """Atomic steps of each call of the sketch (the skill maps' segment widths)."""
    solved_calls: int | None = None
    """Calls up to and including the first during which the task was solved (None: never):
    the sketch's solving prefix (episodes run on after a success, reference section 1)."""

    @property
    def success(self) -> bool:
        """Whether any atomic step of the episode solved the task."""
        return self.solved_calls is not None


@dataclass(frozen=True)
class _EpisodeHow:
    """How one episode's calls are made and where they go."""

    mode: str
    """"train" (exploration) or "eval"."""
    number: int
    """The episode's number within its mode (the log's episode index)."""
    log: bool
    """Log its calls and summary."""
    store: bool
    """Hand its transitions to the buffer (or an on-policy agent's rollout)."""
    deterministic: bool
    """The policy's mean action instead of a sample."""
    driver: Any = None
    """A PlanDriver making the calls (train.demos), or None: the agent makes them."""


@dataclass
class SinceEval:
    """What the gradient steps since the last evaluation add up to (its metrics row)."""

    loss_sums: dict[str, float] = field(default_factory=dict)
    updates: int = 0
    train_s: float = 0.0
    alphas: dict[str, float] = field(default_factory=dict)
    """The latest of each temperature (TEMPERATURES): values, not sums."""

    def updates_per_s(self) -> float | None:
        return self.updates / self.train_s if self.train_s > 0 else None


TEMPERATURES = ("alpha_task", "alpha_param")
"""The keys of Agent.update's output that are temperatures; every other key is a loss or
a diagnostic, averaged over the updates between evaluations."""


class TrainingDiverged(RuntimeError):
    """A loss or temperature stopped being finite: every later update would be lost, so the
    run fails at once (status failed) instead of spending its budget; the checkpoint on disk
    predates the epoch."""


def check_finite(acc: SinceEval, epoch: int) -> None:
    """Raise TrainingDiverged when a loss or temperature since the last evaluation is NaN or
    infinite (round 40's alpha_task reached inf and ran on for its whole budget)."""
    bad = sorted(k for k, v in {**acc.loss_sums, **acc.alphas}.items() if not math.isfinite(v))
    if bad:
        raise TrainingDiverged(
            f"training diverged in epoch {epoch}: {', '.join(bad)} no longer finite; the "
            "run stopped; its last checkpoint predates this epoch"
        )


@dataclass
class Counters:
    """Where a run stands; saved in every checkpoint (as a plain dict, `state_dict`)."""

    atomic_steps: int = 0
    """Exploration + warm-up atomic steps: the x-axis of every curve."""
    warmup_steps: int = 0
    epoch: int = 0
    """Completed epochs."""
    epoch_expl_steps: int = 0
    epoch_train_steps: int = 0
    grad_steps: int = 0
    transitions: int = 0
    train_episodes: int = 0
    eval_episodes: int = 0
    sim_steps: int = 0
    """Every atomic step simulated (evaluation included): the logs' clock."""
    wall_s: float = 0.0
    metrics_rows: int = 0
    last_success: float | None = None
    last_updates_per_s: float | None = None
    since_eval: SinceEval = field(default_factory=SinceEval)

    def state_dict(self) -> dict[str, Any]:
        """Plain values only, so a checkpoint never pickles a reference to this class."""
        return asdict(self)

    @classmethod
    def from_state_dict(cls, d: dict[str, Any]) -> Counters:
        """The counters of a checkpoint (checkpoint format 1: the dict state_dict writes);
        ValueError names what does not fit."""
        if not isinstance(d, dict) or not isinstance(d.get("since_eval"), dict):
            raise ValueError("counters are not a dict with since_eval")
        for kind, names, given in (
            ("counters", {f.name for f in fields(cls)}, d),
            ("since_eval counters", {f.name for f in fields(SinceEval)}, d["since_eval"]),
        ):
            unknown = sorted(set(given) - names)
            if unknown:
                raise ValueError(f"unknown {kind} {', '.join(map(str, unknown))}")
        since = SinceEval(**d["since_eval"])
        return cls(**{k: v for k, v in d.items() if k != "since_eval"}, since_eval=since)


CHECKPOINT_FORMAT = 1
"""The layout of checkpoints/latest.pt this runner writes and reads."""


def checkpoint_counters(folder: Path, state: Any) -> Counters:
    """The counters of a loaded checkpoint; RunFolderError (damaged) when the checkpoint is
    of another format or its counters do not fit this runner's."""
    path = folder / rf.CHECKPOINT
    fmt = state.get("format") if isinstance(state, dict) else None
    if fmt != CHECKPOINT_FORMAT:
        raise rf.damaged(path, f"checkpoint format {fmt!r}, this maple reads {CHECKPOINT_FORMAT}")
    try:
        return Counters.from_state_dict(state.get("counters"))
    except (TypeError, ValueError) as e:
        raise rf.damaged(path, f"counters: {e}") from None


class Runner:
    """One (task, baseline, seed) run writing its run folder; `run()` returns final.json."""

    def __init__(
        self,
        spec: ExperimentSpec,
        folder: Path,
        *,
        budget: str | None = None,
        command: str = "",
        env: Any = None,
        progress: ProgressFn | None = None,
        threads: int | None = 1,
    ):
        self.spec = spec
        self.folder = Path(folder)
        self.budget = budget
        self.command = command
        self.progress = progress
        self.device = resolve_device(spec.device)
        if threads is not None and self.device.type == "cpu":
            # Small networks gain little from intra-op threads, and on a shared machine
            # oversubscribed OpenMP threads spin: 1 thread was 15x faster here under load.
            torch.set_num_threads(threads)
        self._own_env = env is None
        self.env = env
        self._stop = False
        self.logger: Any = None
        self._open_segment: int | None = None
        self._logger_state: dict[str, Any] | None = None
        self.metrics = rf.MetricsFile(self.folder / "metrics.jsonl")
        self.c = Counters()
        self._session_t0 = time.monotonic()
        self._wall_base = 0.0
        self._t_step = 0.015  # seconds per atomic step and per update, refined as it runs
        self._t_update = 0.05
        self.info: dict[str, Any] = {}
        self.walk: SketchWalk | None = None
        """agent.sketch's walk, when the spec fixes the sketch (built in run())."""
        self.demo_plan: Any = None
        """train.demos' plan (maple_cli.plans.Plan), loaded in run()."""

    # ----------------------------------------------------------------------------- set-up
    def request_stop(self) -> None:
        """Stop at the next safe point after writing a checkpoint (signal-handler safe)."""
        self._stop = True

    def _build(self) -> None:
        from maple_cli.agents import ReplayBuffer, make_agent

        spec = self.spec
        random.seed(spec.seed)
        np.random.seed(spec.seed % 2**32)
        torch.manual_seed(spec.seed)
        env = self.env
        self.agent = make_agent(
            env.obs_dim,
            list(env.param_dims),
            spec.agent,
            device=self.device,
            seed=spec.seed,
            reward_max=spec.task.reward_scale,
        )
        self.buffer = None  # an on-policy agent (DAC) keeps its own rollout
        if not self.agent.on_policy:
            self.buffer = ReplayBuffer(
                spec.agent.buffer_size, env.obs_dim, env.max_param_dim, spec.agent.max_calls
            )
        self.rng = np.random.default_rng([spec.seed, 0])
        self.eval_seeds = np.random.SeedSequence([spec.seed, 1]).generate_state(
            max(spec.eval.episodes, spec.eval.final_episodes)
        )

    def _open_logger(self) -> None:
        if not self.spec.logging.mcap:
            return
        self.logger = EpisodeLogger(
            self.folder / "episodes",
            atomic_poses=self.spec.logging.atomic_poses,
            control_period=1.0 / self.spec.task.control_freq,
        )
        if self._logger_state:
            self.logger.load_state_dict(self._logger_state)
        self._segment(self.c.epoch)

    def _segment(self, epoch: int) -> None:
        if self.logger is not None and epoch != self._open_segment:
            self.logger.open_segment(epoch)
            self._open_segment = epoch

    def _write_info(self, status: str, error: str | None = None) -> None:
        self.info.update(
            status=status,
            updated=rf.now_iso(),
            epoch=self.c.epoch,
            total_epochs=self.spec.train.epochs,
            atomic_steps=self.c.atomic_steps,
            error=error,
        )
        rf.atomic_write_json(self.folder / "run.json", self.info)

    def _start_info(self, started: str | None) -> None:
        spec = self.spec
        self.info = {
            "name": spec.name,
            "task": spec.task.env,
            "baseline": spec.baseline,
            "seed": spec.seed,
            "budget": self.budget,
            "version": rf.package_version(),
            "git_rev": rf.git_revision(),
            "command": self.command,
            "status": "running",
            "pid": os.getpid(),
            "started": started or rf.now_iso(),
            "updated": rf.now_iso(),
            "epoch": 0,
            "total_epochs": spec.train.epochs,
            "atomic_steps": 0,
            "error": None,
            "device": str(self.device),
        }

    # ----------------------------------------------------------------------------- state
    def _wall(self) -> float:
        return self._wall_base + time.monotonic() - self._session_t0

    def _save(self) -> None:
        self.c.wall_s = self._wall()
        state = {
            "format": CHECKPOINT_FORMAT,
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict() if self.buffer is not None else None,
            "rng": {
                "runner": self.rng.bit_generator.state,
                "numpy": np.random.get_state(),
                "python": random.getstate(),
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
            },
            "counters": self.c.state_dict(),
            "logger": self.logger.state_dict() if self.logger is not None else None,
        }
        rf.save_checkpoint(self.folder, state)
        self._write_info("running")

    def _load(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        if self.buffer is not None:
            self.buffer.load_state_dict(state["buffer"])
        rng = state["rng"]
        self.rng.bit_generator.state = rng["runner"]
        np.random.set_state(rng["numpy"])
        random.setstate(rng["python"])
        torch.set_rng_state(rng["torch"])
        if rng.get("cuda") is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(rng["cuda"])
        self.c = checkpoint_counters(self.folder, state)
        self._logger_state = state.get("logger")
        self._wall_base = float(self.c.wall_s)
        self._session_t0 = time.monotonic()
        self.metrics.truncate(self.c.metrics_rows)

    # ----------------------------------------------------------------------------- loop
    def run(self, resume: bool = False) -> dict[str, Any] | None:
        """Train to the end (returns final.json's content) or to a stop request (None).

        The environment is built first: a spec error found only there (an unknown task, a
        keypoint the task lacks) raises SpecError before anything is written; a crash there
        is recorded like any other (status failed, error.log).
        """
        build_error: Exception | None = None
        if self.env is None:
            from maple_cli.envs import build_env
            from maple_cli.spec import SpecError

            try:
                self.env = build_env(self.spec, render=self._films_any())
                self._check_camera()
            except SpecError:
                if self.env is not None:
                    self.env.close()
                    self.env = None
                raise
            except Exception as e:  # a crash, not bad input: recorded below with its traceback
                build_error = e
        if self.env is not None:
            try:  # a sketch or a plan the library cannot run: before anything is written
                self._check_walk_and_plan()
            except BaseException:
                self._close()
                raise
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            started = None
            state = None
            if resume and (self.folder / "run.json").is_file():
                started = read_run_file(self.folder / "run.json").get("started")
                try:
                    state = rf.load_checkpoint(self.folder)
                except OSError as e:
                    raise rf.unreadable(self.folder / rf.CHECKPOINT, e) from None
                except (RuntimeError, EOFError, pickle.UnpicklingError) as e:
                    # a cut or corrupted file (torch reports a broken zip as RuntimeError)
                    raise rf.damaged(self.folder / rf.CHECKPOINT, rf.short_reason(e)) from None
                if state is not None:
                    checkpoint_counters(self.folder, state)  # a damaged one: before any write
            self._start_info(started)
            spec_yaml = rf.spec_to_yaml(self.spec).encode()
            rf.atomic_write_bytes(self.folder / "spec.yaml", spec_yaml)
        except BaseException:
            self._close()
            raise
        try:
            if build_error is not None:
                raise build_error
            self._build()
            if state is not None:
                self._load(state)
            elif self.metrics.path.exists():
                self.metrics.truncate(0)
            self._write_info("running")
            self._open_logger()
            finished = self._loop()
        except BaseException as exc:
            self._write_info("failed", f"{type(exc).__name__}: {exc}")
            (self.folder / "error.log").write_text(traceback.format_exc())
            raise
        finally:
            self._close()
        if not finished:
            self._write_info("stopped")
            return None
        self._write_info("done")
        return rf.read_json(self.folder / "final.json")

    def _check_walk_and_plan(self) -> None:
        """agent.sketch's walk and train.demos' plan, checked against the env."""
        from maple_cli.plans import load_plan
        from maple_cli.spec import SpecError

        spec = self.spec
        if spec.agent.sketch.primitives:
            self.walk = SketchWalk(spec.agent.sketch, self.env.names)
        demos = spec.train.demos
        if demos.episodes and demos.plan:
            try:
                self.demo_plan = load_plan(demos.plan, self.env)
            except OSError as e:
                raise SpecError(
                    [
                        f"train.demos.plan: cannot read {demos.plan} ({type(e).__name__}); "
                        "give a plan file, e.g. specs/plans/lift.yaml"
                    ]  # fmt: skip
                ) from None

    def _films_any(self) -> bool:
        v = self.spec.logging.video
        return v.evaluations != "none" and v.episodes > 0

    def _check_camera(self) -> None:
        """A camera the task lacks is a spec error, found before anything is written."""
        if not self._films_any():
            return
        from maple_cli.spec import SpecError

        names = camera_names(self.env)
        camera = self.spec.logging.video.camera
        if camera not in names:
            raise SpecError(
                [
                    f"logging.video.camera: {camera!r} is not a camera of "
                    f"{self.spec.task.env} (known: {', '.join(names)}); or set "
                    "logging.video.evaluations: none"
                ]
            )

    def _recorder(self, final: bool, index: int) -> Recorder | None:
        """A recorder for evaluation episode `index`, if logging.video films it."""
        v = self.spec.logging.video
        wanted = v.evaluations == "all" or (v.evaluations == "final" and final)
        sim = getattr(getattr(self.env, "env", None), "sim", None)
        if not wanted or index >= v.episodes or sim is None:
            return None
        if getattr(sim, "_render_context_offscreen", None) is None and not self._own_env:
            return None  # an env passed in without an offscreen renderer
        return Recorder(self.env, width=v.width, height=v.height, camera=v.camera)

    def _close(self) -> None:
        if self.logger is not None:
            self.logger.close()
            self.logger = None
        if self._own_env and self.env is not None:
            self.env.close()
            self.env = None

    def _loop(self) -> bool:
        spec, c = self.spec, self.c
        tr = spec.train
        demos = tr.demos.episodes if self.demo_plan is not None else 0
        # the warm-up lasts at least until the plan demonstrations are done
        while c.warmup_steps < tr.warmup_steps or c.train_episodes < demos:
            if self._stop:
                self._save()
                return False
            demo = c.train_episodes < demos
            steps = self._episode("train", store=True, demo=demo).atomic_steps
            c.warmup_steps += steps
            if c.warmup_steps >= tr.warmup_steps and c.train_episodes >= demos:
                self._save()  # warm-up can be long: never redo it
        while c.epoch < tr.epochs:
            n = c.epoch + 1
            if c.epoch % spec.logging.segment_epochs == 0:
                self._segment(c.epoch)
            while c.epoch_expl_steps < tr.expl_steps_per_epoch:
                if self._stop:
                    self._save()
                    return False
                c.epoch_expl_steps += self._episode("train", store=True).atomic_steps
            if not self._train():
                self._save()
                return False
            check_finite(c.since_eval, n)
            last = n == tr.epochs
            if n % spec.eval.every == 0 or last:
                self._evaluate(final=last, epoch=n)
            c.epoch = n
            c.epoch_expl_steps = c.epoch_train_steps = 0
            if n % tr.checkpoint_every == 0 or last:
                self._save()
            else:
                self._write_info("running")
            if self._stop and not last:
                self._save()
                return False
        if not (self.folder / "final.json").is_file():
            # resumed with train.epochs at or below the epochs already done
            self._evaluate(final=True, epoch=c.epoch)
            self._save()
        self._report("done")
        return True

    def _train(self) -> bool:
        """The epoch's gradient steps; False when a stop request interrupted them."""
        spec, c = self.spec, self.c
        acc = c.since_eval
        bs = spec.agent.batch_size
        if self.buffer is None:  # on-policy: the agent updated during the episodes
            c.epoch_train_steps = spec.train.train_steps_per_epoch
            return True
        while c.epoch_train_steps < spec.train.train_steps_per_epoch:
            if self._stop:
                return False
            if self.buffer.size == 0:
                c.epoch_train_steps = spec.train.train_steps_per_epoch
                break
            t0 = time.perf_counter()
            batch = self.buffer.sample(bs, self.rng, self.device)
            out = self.agent.update(batch, c.epoch)
            dt = time.perf_counter() - t0
            acc.train_s += dt
            acc.updates += 1
            self._t_update = 0.95 * self._t_update + 0.05 * dt
            for k, v in out.items():
                v = float(v)
                if k in TEMPERATURES:
                    acc.alphas[k] = v
                else:
                    acc.loss_sums[k] = acc.loss_sums.get(k, 0.0) + v
            c.epoch_train_steps += 1
            c.grad_steps += 1
            if c.epoch_train_steps % 10 == 0:
                self._report("train")
        return True

    def _episode(
        self,
        mode: str,
        *,
        store: bool,
        seed: int | None = None,
        deterministic: bool = False,
        recorder: Recorder | None = None,
        demo: bool = False,
    ) -> EpisodeResult:
        """One episode of calls; exploration episodes fill the buffer and the counters.
        `demo`: train.demos' plan makes the calls instead of the agent."""
        env, c = self.env, self.c
        if seed is None:
            seed = int(self.rng.integers(2**31 - 1))
        train = mode == "train"
        episode_no = c.train_episodes if train else c.eval_episodes
        every = self.spec.logging.train_episodes_every
        log = self.logger is not None and (not train or (every > 0 and episode_no % every == 0))
        dt_sim = 1.0 / self.spec.task.control_freq
        res = EpisodeResult()
        t0 = time.perf_counter()
        obs = env.reset(seed=seed)
        driver = None
        if demo:
            from maple_cli.plans import PlanDriver

            driver = PlanDriver(env, self.demo_plan, seed)
        with env.watching(recorder.grab if recorder is not None else None):
            how = _EpisodeHow(mode, episode_no, log, store, deterministic, driver)
            self._calls(env, obs, res, how)
        if res.atomic_steps:
            per = (time.perf_counter() - t0 - (recorder.seconds if recorder else 0.0)) / (
                res.atomic_steps
            )
            self._t_step = 0.8 * self._t_step + 0.2 * per
        if log:
            self.logger.log_episode(
                episode=episode_no,
                mode=mode,
                summary={
                    "calls": res.calls,
                    "atomic_steps": res.atomic_steps,
                    "task_reward": res.task_reward,
                    "reward_norm": self._norm(res.task_reward),
                    "return": res.ret,
                    "success": res.success,
                    "sketch": res.sketch,
                    "epoch": c.epoch,
                    "seed": int(seed),
                    **({"demo": True} if demo else {}),
                },
                sim_time=c.sim_steps * dt_sim,
            )
        if train:
            c.train_episodes += 1
        else:
            c.eval_episodes += 1
        if not train:
            self._report("eval")
        elif c.warmup_steps < self.spec.train.warmup_steps:
            self._report("warmup")
        else:
            self._report("explore")
        return res

    def _calls(self, env: Any, obs: np.ndarray, res: EpisodeResult, how: _EpisodeHow) -> None:
        """The episode's calls until its budget is spent (or `how.driver`'s plan is over),
        into `res`."""
        c = self.c
        train = how.mode == "train"
        dt_sim = 1.0 / self.spec.task.control_freq
        walk = self.walk
        if walk is not None:
            walk.reset()
        while True:
            if how.driver is not None:  # a plan demonstration
                call = how.driver.next()
                if call is None:
                    break
                a, x = call[0], np.asarray(call[1], dtype=np.float32)
            else:
                forced = walk.current() if walk is not None else None
                a, x = self.agent.act(obs, res.calls, how.deterministic, primitive=forced)
            next_obs, r, done, info = env.step(int(a), x)
            steps = int(info["atomic_steps"])
            res.atomic_steps += steps
            c.sim_steps += steps
            if train:
                c.atomic_steps += steps
            if how.log:
                self.logger.log_call(
                    episode=how.number,
                    call=res.calls,
                    mode=how.mode,
                    info=info,
                    params=[float(v) for v in np.asarray(x).ravel()],
                    reward=float(r),
                    sim_time=c.sim_steps * dt_sim,
                )
            if info.get("discard"):
                if how.store and self.buffer is None:
                    self.agent.drop_pending()
                break  # overran the budget: outside the episode, not a transition
            nxt, walked_out = NO_NEXT_ACTION, False
            if walk is not None:
                walk.advance(float(info["affordance"]))
                following = walk.current()
                walked_out = following is None
                nxt = NO_NEXT_ACTION if walked_out else following
            if how.store and self.buffer is None:  # on-policy: the agent's rollout
                self._on_policy_step(float(r), next_obs, done or walked_out)
            elif how.store:
                # Never terminal: the episode's end is its time limit, so the target
                # bootstraps through the last call too (see the module docstring); only
                # a fixed sketch's walk ends in a terminal state.
                self.buffer.add(
                    obs, res.calls, int(a), x, float(r), next_obs, res.calls + 1, walked_out, nxt
                )
                c.transitions += 1
            res.task_reward += float(info["task_reward_sum"])
            res.ret += float(r)
            if info["task_success_any"] and res.solved_calls is None:
                res.solved_calls = res.calls + 1
            res.sketch.append(str(info["primitive"]))
            res.call_steps.append(int(info["atomic_steps"]))
            res.calls += 1
            obs = next_obs
            if done or walked_out:
                break

    def _on_policy_step(self, reward: float, next_obs: np.ndarray, end: bool) -> None:
        """Hand a transition to an on-policy agent; a finished rollout's update is counted
        and its losses go into the next metrics row like the gradient steps' do."""
        c = self.c
        t0 = time.perf_counter()
        out = self.agent.observe(reward, next_obs, end)
        c.transitions += 1
        if out is None:
            return
        acc = c.since_eval
        acc.train_s += time.perf_counter() - t0
        acc.updates += 1
        c.grad_steps += 1
        for k, v in out.items():
            acc.loss_sums[k] = acc.loss_sums.get(k, 0.0) + float(v)

    def _norm(self, task_reward: float) -> float:
        """The paper's 0-100 episode score: summed task reward / (horizon x reward_scale)."""
        t = self.spec.task
        return 100.0 * task_reward / (t.horizon * t.reward_scale)

    def _evaluate(self, final: bool, epoch: int) -> None:
        """Deterministic-policy episodes from fixed seeds; a metrics row (and final.json)."""
        spec, c = self.spec, self.c
        n = spec.eval.final_episodes if final else spec.eval.episodes
        results = []
        video_s = 0.0
        for i, s in enumerate(self.eval_seeds[:n]):
            rec = self._recorder(final, i)
            results.append(
                self._episode("eval", store=False, seed=int(s), deterministic=True, recorder=rec)
            )
            if rec is not None and rec.frames:
                t0 = time.perf_counter()
                name = f"final_ep{i:02d}" if final else f"epoch_{epoch:04d}_ep{i:02d}"
                path = self.folder / "videos" / f"{name}.mp4"
                write_mp4(path, rec.frames, spec.task.control_freq)
                video_s += rec.seconds + time.perf_counter() - t0
        acc = c.since_eval
        ups = acc.updates_per_s() or 0.0
        row = {
            "epoch": epoch,
            "atomic_steps": c.atomic_steps,
            "wall_s": round(self._wall(), 3),
            "success_rate": float(np.mean([r.success for r in results])),
            "reward_norm": float(np.mean([self._norm(r.task_reward) for r in results])),
            "return_mean": float(np.mean([r.ret for r in results])),
            "episodes": n,
            "losses": {k: v / max(acc.updates, 1) for k, v in acc.loss_sums.items()},
            "alpha_task": acc.alphas.get("alpha_task"),
            "alpha_param": acc.alphas.get("alpha_param"),
            "updates_per_s": round(ups, 3),
            "grad_steps": c.grad_steps,
            "transitions": c.transitions,
        }
        if video_s:
            row["video_s"] = round(video_s, 3)
        self.metrics.append(row)
        c.metrics_rows += 1
        c.last_success = row["success_rate"]
        c.last_updates_per_s = row["updates_per_s"] or None
        c.since_eval = SinceEval()
        if self.logger is not None:
            self.logger.log_metrics(row, c.sim_steps / spec.task.control_freq)
        if final:
            rf.atomic_write_json(
                self.folder / "final.json",
                {
                    "success_rate": row["success_rate"],
                    "reward_norm": row["reward_norm"],
                    "episodes": n,
                    "atomic_steps": c.atomic_steps,
                    "sketches": [r.sketch for r in results],
                    "call_steps": [r.call_steps for r in results],
                    "successes": [r.success for r in results],
                    "solved_calls": [r.solved_calls for r in results],
                    "epoch": epoch,
                    "wall_s": row["wall_s"],
                    **({"video_s": row["video_s"]} if video_s else {}),
                },
            )
        self._report("evaluated")

    # ----------------------------------------------------------------------------- progress
    def _remaining_s(self) -> float:
        spec, c = self.spec, self.c
        tr = spec.train
        left_epochs = tr.epochs - c.epoch
        steps = max(tr.warmup_steps - c.warmup_steps, 0)
        steps += max(left_epochs * tr.expl_steps_per_epoch - c.epoch_expl_steps, 0)
        updates = max(left_epochs * tr.train_steps_per_epoch - c.epoch_train_steps, 0)
        done_ep = c.epoch
        evals = sum(1 for n in range(done_ep + 1, tr.epochs + 1) if n % spec.eval.every == 0) + (
            0 if tr.epochs % spec.eval.every == 0 else 1
        )
        steps += evals * spec.eval.episodes * spec.task.horizon
        return steps * self._t_step + updates * self._t_update

    def total_steps(self) -> int:
        tr = self.spec.train
        return tr.warmup_steps + tr.epochs * tr.expl_steps_per_epoch

    def _report(self, phase: str) -> None:
        if self.progress is None:
            return
        c = self.c
        acc = c.since_eval
        self.progress(
            {
                "phase": phase,
                "atomic_steps": c.atomic_steps,
                "total_steps": self.total_steps(),
                "epoch": c.epoch,
                "epochs": self.spec.train.epochs,
                "last_success": c.last_success,
                "updates_per_s": acc.updates_per_s() or c.last_updates_per_s,
                "eta_s": self._remaining_s(),
            }
        )


def seconds_str(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "-"
    s = int(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
