"""The PAMDP environment: one `step` = one primitive call of many atomic control steps.

Follows docs/contracts.md ("The PAMDP environment") and the reference's call semantics:
the affordance score is computed once from the state at the start of the call; the call's
task reward is the env reward of its LAST atomic step; the returned reward subtracts
`affordances.scale * (1 - score)`. The episode budget is counted in atomic steps: a call
that ends past the horizon is executed in full, marked `discard`, and ends the episode.
"""

from __future__ import annotations

import numpy as np

from maple_cli.control import ArmController
from maple_cli.envs import affordance
from maple_cli.envs.lean_loop import LeanLoop, LeanLoopUnsupported
from maple_cli.envs.watch import AtomicStepHook
from maple_cli.primitives.interpreter import ProgramRun, bind, reached_point
from maple_cli.spec import SpecError
from maple_cli.spec.primitive import PrimitiveSpec
from maple_cli.spec.schema import ExperimentSpec


class PrimitiveEnv(AtomicStepHook):
    """A robosuite task driven through a library of behavior primitives."""

    def __init__(self, spec: ExperimentSpec, env, library: list[PrimitiveSpec]) -> None:
        self.spec = spec
        self.env = env
        self.library = library
        ws = spec.workspace
        self.ctrl = ArmController(
            env,
            spec.task.controller,
            spec.task.gripper,
            np.asarray(ws.position_limits.low),
            np.asarray(ws.position_limits.high),
        )
        self._lean: LeanLoop | None = None
        loop = spec.task.control_loop
        if loop != "robosuite":
            try:
                self._lean = LeanLoop(env, exact=loop == "exact")
            except LeanLoopUnsupported as e:
                raise SpecError(
                    [
                        f"task.control_loop: {loop} cannot drive {spec.task.env} ({e}); "
                        "set task.control_loop: robosuite"
                    ]
                ) from None
        if hasattr(env, "lean_task_code"):
            # a task's exact, faster per-step code (MapleWipe's marker test) goes with the
            # lean loop; robosuite's loop runs robosuite's own
            env.lean_task_code = self._lean is not None
        self._env_step = env.step if self._lean is None else self._lean.step
        atomic_dim = self.ctrl.atomic_dim
        self.atomic_dim = atomic_dim
        self.names = [p.name for p in library]
        self.param_dims = [p.dim(atomic_dim) for p in library]
        self.max_param_dim = max(1, *self.param_dims)
        self.horizon = spec.task.horizon
        self._obs_keys = list(spec.task.observations)
        aff = spec.affordances
        self._aff_scale = aff.scale
        self._aff_sharpness = aff.sharpness
        self._groups = [aff.groups.get(p.affordance) if p.affordance else None for p in library]
        self._thresholds = [
            None if g is None else np.asarray(g.threshold, dtype=float) for g in self._groups
        ]
        self.record_objects = spec.logging.atomic_poses
        # `on_atomic_step` (AtomicStepHook) is called after every atomic step: `calls`,
        # `call_name` and `atomic_step` then say which call and step it is.
        self.steps_used = 0
        self.calls = 0
        """Calls finished in this episode (the running call's index, from 0)."""
        self.call_name = ""
        """The primitive of the running (or last) call."""
        self.atomic_step = 0
        """Atomic steps taken in this episode, the running call's included."""
        self._obs_dict: dict | None = None
        self._last_obs = self.reset(None)
        self.obs_dim = int(self._last_obs.shape[0])

    # -- episode -----------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start an episode; a given seed makes the initial state reproducible."""
        if seed is not None:
            # robosuite 1.5 draws placements and joint noise from env.rng (shared by the
            # placement samplers): reseed it in place so every holder sees the new stream.
            self.env.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state
            np.random.seed(seed % (2**32))
        self._obs_dict = self.env.reset()
        if self._lean is not None:
            self._lean.reset()
        self.ctrl.reset()
        self.steps_used = self.calls = self.atomic_step = 0
        self.call_name = ""
        self._last_obs = self._vector(self._obs_dict)
        return self._last_obs

    def _vector(self, obs: dict) -> np.ndarray:
        try:
            parts = [np.ravel(obs[k]) for k in self._obs_keys]
        except KeyError:  # first seen at the reset in __init__, while the task is built
            missing = ", ".join(repr(k) for k in self._obs_keys if k not in obs)
            raise SpecError(
                [
                    f"task.observations: {missing} not produced by {self.spec.task.env} "
                    f"(known: {', '.join(sorted(obs))})"
                ]
            ) from None
        return np.concatenate(parts).astype(np.float32)

    def points(self) -> dict[str, np.ndarray]:
        """The task's named points now (keypoints and plans refer to them)."""
        return self.env.maple_points()

    def yaws(self) -> dict[str, float]:
        return self.env.maple_yaws()

    def task_success(self) -> bool:
        return bool(self.env._check_success())

    # -- one primitive call ------------------------------------------------------------
    def step(self, index: int, params: np.ndarray) -> tuple[np.ndarray, float, bool, dict]:
        """Run primitive `index` with padded parameters `params` in [-1, 1]."""
        if self.steps_used >= self.horizon:
            raise RuntimeError("the episode's atomic-step budget is spent: call reset()")
        prim = self.library[index]
        d = self.param_dims[index]
        flat = np.asarray(params, dtype=float).ravel()
        values = bind(prim, flat[:d], self.spec.workspace, self.atomic_dim)

        objects_now = self.env.maple_points()
        x = reached_point(prim, values)
        pts = affordance.group_points(self._groups[index], objects_now)
        if pts is None:
            score = 1.0
        else:
            x = self.ctrl.pos() if x is None else x
            score = affordance.score(pts, x, self._thresholds[index], self._aff_sharpness)

        run = ProgramRun(prim, values, self.ctrl, self.spec.workspace.lift_height)
        self.call_name = prim.name
        env, ctrl, cap = self.env, self.ctrl, prim.step_cap
        eef: list[list[float]] = []
        objects: dict[str, list[list[float]]] = {}
        reward_sum = reward = 0.0
        success_any = False
        steps = 0
        obs = self._obs_dict
        while steps < cap:
            a = run.next_action()
            if a is None:
                if steps > 0:
                    break
                # every call costs at least one atomic step, so episodes always end
                a = ctrl.toward(ctrl.pos(), ctrl.yaw() if ctrl.has_yaw else None, 0.0)
            obs, reward, _, _ = self._env_step(ctrl.atomic_to_env(a))
            steps += 1
            reward_sum += reward
            success_any = success_any or bool(env._check_success())
            eef.append([*ctrl.pos().tolist(), *ctrl.quat_xyzw().tolist()])
            if self.record_objects:
                for name, p in env.maple_points().items():
                    objects.setdefault(name, []).append([float(v) for v in p])
            self.atomic_step = self.steps_used + steps
            self._atomic_step_done()
        prim_success = run.done or run.next_action() is None
        self._obs_dict = obs
        self.steps_used += steps
        self.calls += 1
        task_success = bool(env._check_success())
        discard = self.steps_used > self.horizon
        done = self.steps_used >= self.horizon
        self._last_obs = self._vector(obs)
        info = {
            "primitive": prim.name,
            "params_world": {k: [float(u) for u in v] for k, v in values.items()},
            "atomic_steps": steps,
            "steps_used": self.steps_used,
            "primitive_success": bool(prim_success),
            "affordance": float(score),
            "task_reward": float(reward),
            "task_reward_sum": float(reward_sum),
            "task_success": task_success,
            "task_success_any": success_any or task_success,
            "discard": discard,
            "eef": eef,
            "objects": objects,
        }
        total = float(reward) - self._aff_scale * (1.0 - score)
        return self._last_obs, total, done, info

    def close(self) -> None:
        self.env.close()
