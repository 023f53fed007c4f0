"""Where a run's wall time goes: the env's steps, acting, callbacks, sampling and updates.

:class:`StepTimingVecEnv` times the env's steps from outside (a VecEnv wrapper, so nothing of the env is replaced);
:class:`TimingCallback` times its child callbacks (evaluation, checkpoints) and logs the breakdown as ``time/*``;
CoReSAC's phases come from its ``update_observers``::

    model = CoReSAC("CnnPolicy", StepTimingVecEnv(DummyVecEnv([make_env])))
    model.learn(n, callback=TimingCallback([ResumableCheckpointCallback(10_000, "run")]))
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn


class StepTimingVecEnv(VecEnvWrapper):
    """A VecEnv wrapper that adds up the wall time spent stepping the envs it wraps (``step_async`` and
    ``step_wait``: simulation, rendering, distractions, the automatic reset at an episode's end, and every wrapper
    below it); :class:`TimingCallback` reports it as ``time/env_s``.

    ``sb3_core.zoo.experiment`` builds every env in one (the evaluation env too, so that both have the same wrapper
    chain, as SB3's ``sync_envs_normalization`` walks them side by side).

    :param venv: the env to time.
    """

    def __init__(self, venv: VecEnv):
        super().__init__(venv)
        #: Seconds spent stepping so far.
        self.seconds = 0.0

    def step_async(self, actions: np.ndarray) -> None:
        start = time.perf_counter()
        try:
            self.venv.step_async(actions)
        finally:
            self.seconds += time.perf_counter() - start

    def step_wait(self) -> VecEnvStepReturn:
        start = time.perf_counter()
        try:
            return self.venv.step_wait()
        finally:
            self.seconds += time.perf_counter() - start

    def reset(self) -> VecEnvObs:
        return self.venv.reset()


def step_timer(env: VecEnv | None) -> StepTimingVecEnv | None:
    """The :class:`StepTimingVecEnv` in ``env``'s wrapper chain, ``None`` when it has none."""
    while isinstance(env, VecEnvWrapper):
        if isinstance(env, StepTimingVecEnv):
            return env
        env = env.venv
    return None


class TimingCallback(CallbackList):
    """Log where wall time goes, cumulated since training started.

    * ``time/env_s``: stepping the env (simulation, rendering, distractions), for a training env built in a
      :class:`StepTimingVecEnv` (as ``sb3_core.zoo.train`` builds it; without one, this time is part of ``act``);
    * ``time/act_s``: the rest of data collection (policy forward, latent filtering, storing transitions);
    * ``time/callbacks_s``: inside the ``timed_callbacks`` (evaluation, checkpoints), which run during collection;
    * ``time/update_s``: ``train()`` (forward, losses, backward, optimizer steps), less the sampling where it is
      measured;
    * ``time/env_ms_per_step`` and ``time/update_ms_per_grad_step``: per-unit costs;
    * for models with CoReSAC's ``update_observers`` (per-phase timers inside ``train()``), also ``time/sample_s``
      (the replay buffer's sampling), ``time/world_model_s``, ``time/critic_s``, ``time/actor_s``. SB3's SAC and
      RADSAC report no phases: their ``train()`` is timed as a whole, sampling included in ``time/update_s``.

    Nothing is replaced on the env, the buffer or the callbacks: the env is timed by its wrapper, the update phases
    by the algorithm's own hook, and the ``timed_callbacks`` are this callback's children (as in SB3's
    ``CallbackList``, in their order), whose ``on_step`` it times.

    :param timed_callbacks: callbacks whose ``on_step`` time is reported apart from ``act``; they run as children
        of this one, so they must not also be passed to ``learn`` on their own.
    """

    def __init__(self, timed_callbacks: list[BaseCallback] | None = None, verbose: int = 0):
        super().__init__(list(timed_callbacks or []))
        self.verbose = verbose
        self.totals = {"act": 0.0, "callbacks": 0.0, "update": 0.0}
        self._env_timer: StepTimingVecEnv | None = None
        self._env_seconds_at_start = 0.0
        self._env_steps = 0
        self._updates_at_start = 0
        self._phase_start = 0.0
        self._in_train = False
        self._own_phases = False
        self._phase_seconds: dict[str, float] = {}
        self._env_at_phase = self._callbacks_at_phase = self._sample_at_phase = 0.0

    @property
    def timed_callbacks(self) -> list[BaseCallback]:
        """The callbacks whose ``on_step`` is timed (this callback's children)."""
        return self.callbacks

    # ---------------------------------------------------------------------------------------------- events
    def _on_training_start(self) -> None:
        super()._on_training_start()
        self._env_timer = step_timer(self.model.get_env())
        if self._env_timer is not None:
            # The env's steps before this callback's first learn() are not counted; a later learn() adds to them.
            self._env_seconds_at_start = self._env_timer.seconds - self.totals.get("env", 0.0)
            self.totals = {"env": self.totals.get("env", 0.0), **self.totals}
        self._updates_at_start = getattr(self.model, "_n_updates", 0)
        self._phase_start = time.perf_counter()
        # CoReSAC times its own update phases for its update observers.
        observers = getattr(self.model, "update_observers", None)
        self._own_phases = isinstance(observers, list)
        if isinstance(observers, list):
            self.totals.setdefault("sample", 0.0)
            if self._on_update not in observers:
                observers.append(self._on_update)

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self._in_train:
            # The time between the end of a rollout and the start of the next one is train().
            self._collect_phases()
            self.totals["update"] += now - self._phase_start - self._sample_in_phase
            self._in_train = False
            self._record()
        self._phase_start = now
        self._env_at_phase = self._env_seconds()
        self._callbacks_at_phase = self.totals["callbacks"]
        super()._on_rollout_start()

    def _on_step(self) -> bool:
        self._env_steps += self.training_env.num_envs
        start = time.perf_counter()
        try:
            return super()._on_step()
        finally:
            self.totals["callbacks"] += time.perf_counter() - start

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        other = self._env_seconds() - self._env_at_phase + self.totals["callbacks"] - self._callbacks_at_phase
        self.totals["act"] += now - self._phase_start - other
        self._phase_start = now
        self._in_train = True
        self._sample_at_phase = self.totals.get("sample", 0.0)
        self._record()
        super()._on_rollout_end()

    def _on_training_end(self) -> None:
        if self._own_phases and self.model is not None:
            observers = self.model.update_observers  # type: ignore[attr-defined]
            if self._on_update in observers:
                observers.remove(self._on_update)
            self._own_phases = False
        self._in_train = False
        super()._on_training_end()

    # ---------------------------------------------------------------------------------------------- helpers
    def _env_seconds(self) -> float:
        """Seconds the training env has spent stepping since training started (0 without a timer)."""
        if self._env_timer is None:
            return 0.0
        self.totals["env"] = self._env_timer.seconds - self._env_seconds_at_start
        return self.totals["env"]

    @property
    def _sample_in_phase(self) -> float:
        return self.totals.get("sample", 0.0) - self._sample_at_phase

    def _on_update(self, report: Any) -> None:
        for name, seconds in report.phase_seconds.items():
            self._phase_seconds[name] = self._phase_seconds.get(name, 0.0) + seconds

    def _collect_phases(self) -> None:
        for name, seconds in self._phase_seconds.items():
            self.totals[name] = self.totals.get(name, 0.0) + seconds
        self._phase_seconds.clear()

    def _record(self) -> None:
        self._env_seconds()
        for key, value in self.totals.items():
            self.logger.record(f"time/{key}_s", round(value, 3))
        if self._env_steps and self._env_timer is not None:
            self.logger.record("time/env_ms_per_step", round(1000 * self.totals["env"] / self._env_steps, 3))
        updates = getattr(self.model, "_n_updates", 0) - self._updates_at_start
        if updates:
            self.logger.record("time/update_ms_per_grad_step", round(1000 * self.totals["update"] / updates, 3))
