"""The ``time/*`` breakdown without replacing anything: the env timed by its wrapper, evaluations and checkpoints as the
timing callback's children, the update phases through CoReSAC's ``update_observers``."""

from __future__ import annotations

import time

import gymnasium as gym
import pytest
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo.timing import StepTimingVecEnv, TimingCallback, step_timer
from test_zoo_toy_env import TOY_ID, one_torch_thread  # noqa: F401  (fixture)

SLEEP = 0.01  # seconds per env step (the toy env's step_sleep)


def _toy(step_sleep: float = 0.0) -> Monitor:
    return Monitor(gym.make(TOY_ID, height=8, width=8, episode_length=10, step_sleep=step_sleep))


def _env(step_sleep: float = SLEEP) -> StepTimingVecEnv:
    return StepTimingVecEnv(DummyVecEnv([lambda: _toy(step_sleep)]))


class _Slow(BaseCallback):
    """Sleeps in every ``on_step``; records whether anything of the run was replaced on an instance meanwhile."""

    def __init__(self, seconds: float, stop_after: int | None = None):
        super().__init__()
        self.seconds, self.stop_after = seconds, stop_after
        self.replaced: set[str] = set()

    def _on_step(self) -> bool:
        time.sleep(self.seconds)
        env, buffer = self.model.get_env(), self.model.replay_buffer
        self.replaced |= {f"env.{name}" for name in ("step", "step_wait", "step_async") if name in vars(env)}
        self.replaced |= {f"buffer.{name}" for name in ("sample", "sample_sequences") if name in vars(buffer)}
        self.replaced |= {"callback.on_step"} if "on_step" in vars(self) else set()
        return self.stop_after is None or self.n_calls < self.stop_after


def test_the_wrapper_counts_the_time_spent_stepping_and_nothing_else():
    env = _env()
    env.reset()
    assert env.seconds == 0.0  # a reset is not a step
    for _ in range(5):
        env.step([env.action_space.sample()])
        time.sleep(0.1)  # time between steps is not counted
    # 5 steps of at least SLEEP each; the upper bound leaves a loaded machine room, not the 0.5 s between steps.
    assert 5 * SLEEP <= env.seconds < 5 * SLEEP + 0.4
    assert step_timer(env) is env and step_timer(env.venv) is None


def test_timing_splits_env_callbacks_and_acting_and_times_its_children_without_replacing_anything(tmp_path):
    from stable_baselines3.common.logger import configure

    env = _env()
    model = SAC(
        "MlpPolicy",
        env,
        buffer_size=200,
        learning_starts=20,
        batch_size=8,
        train_freq=10,
        policy_kwargs={"net_arch": [8]},
        seed=0,
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    child = _Slow(0.02)
    timing = TimingCallback([child])
    model.learn(60, callback=timing, log_interval=1)
    assert child.n_calls == 60 and not child.replaced
    assert timing.totals["env"] >= 60 * SLEEP and timing.totals["callbacks"] >= 60 * 0.02
    assert timing.totals["env"] == pytest.approx(env.seconds)  # the one training env, timed from the start
    assert timing.totals["update"] > 0
    columns = set((tmp_path / "progress.csv").read_text().splitlines()[0].split(","))
    assert {
        "time/env_s",
        "time/act_s",
        "time/callbacks_s",
        "time/update_s",
        "time/env_ms_per_step",
        "time/update_ms_per_grad_step",
    } <= columns
    # SAC reports no update phases: its train() is timed whole, and no sampling time is made up.
    assert "sample" not in timing.totals and "time/sample_s" not in columns


def test_a_child_that_stops_training_stops_it():
    model = SAC("MlpPolicy", _env(0.0), buffer_size=200, learning_starts=100, policy_kwargs={"net_arch": [8]})
    child = _Slow(0.0, stop_after=7)
    model.learn(50, callback=TimingCallback([child]))
    assert child.n_calls == 7 and model.num_timesteps == 7


def test_without_the_wrapper_there_is_no_env_share():
    model = SAC("MlpPolicy", DummyVecEnv([_toy]), buffer_size=200, learning_starts=100, policy_kwargs={"net_arch": [8]})
    timing = TimingCallback()
    model.learn(20, callback=timing)
    assert "env" not in timing.totals and timing.totals["act"] > 0


def test_coresac_reports_its_sampling_and_phases_and_lets_go_of_the_model():
    pytest.importorskip("sb3_core.core_sac")
    from test_tools_progress import _model

    model = _model()
    env = StepTimingVecEnv(model.get_env())
    model.set_env(env)
    timing = TimingCallback()
    model.learn(40, callback=timing)
    assert model._n_updates > 0 and model.update_observers == []
    phases = {"sample", "world_model", "critic", "actor"}
    assert phases <= set(timing.totals) and all(timing.totals[name] > 0 for name in phases)
    # The phases lie inside train(): update is what the sampling left of it, so it holds the other three phases.
    assert timing.totals["update"] >= 0.9 * (
        timing.totals["world_model"] + timing.totals["critic"] + timing.totals["actor"]
    )
