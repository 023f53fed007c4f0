"""``CoreExperimentManager`` built directly with explicit arguments (as ``sb3_core.zoo.train`` builds it for rl_zoo3)
trains a tiny run: no class attribute to set first, the env timed by its wrapper, the callbacks built as they are."""

from __future__ import annotations

import numpy as np
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from test_zoo_toy_env import TINY_SAC, TOY_ID, one_torch_thread  # noqa: F401  (fixture)
from train_runs import experiment_manager

STEPS = TINY_SAC["n_timesteps"]

ENTRY = {
    **TINY_SAC,
    "eval_freq": 150,  # the command line's 100 wins: eval_freq is in explicit_cli
    "save_freq": 150,  # wins over the 100 passed: save_freq is not
}


def _manager(tmp_path, **options):
    conf = tmp_path / "conf.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: ENTRY}))
    return experiment_manager(
        tmp_path, TOY_ID, conf, seed=1, verbose=0, eval_freq=100, n_eval_episodes=5, save_freq=100, **options
    )


def test_a_manager_built_with_explicit_arguments_trains_a_tiny_run(tmp_path, capsys):
    from sb3_core.zoo.callbacks import AtomicEvalCallback
    from sb3_core.zoo.experiment import CoreExperimentManager
    from sb3_core.zoo.timing import StepTimingVecEnv, TimingCallback

    user_argv = ("--algo", "sac", "--env", TOY_ID, "--eval-freq", "100")
    manager = _manager(tmp_path, explicit_cli=frozenset({"eval_freq"}), user_argv=user_argv)
    other = _manager(tmp_path)  # a second manager, made meanwhile, changes nothing of the first
    assert other.save_path != manager.save_path and other.explicit_cli == frozenset() and other.user_argv == ()
    assert not hasattr(CoreExperimentManager, "explicit_cli") and not hasattr(CoreExperimentManager, "last_manager")
    model, saved = manager.setup_experiment()
    printed = capsys.readouterr().out
    assert f"Loading hyperparameters from: {manager.config}" in printed and "('batch_size', 16)" in printed
    assert isinstance(model.get_env(), StepTimingVecEnv)
    (timing,) = [c for c in manager.callbacks if isinstance(c, TimingCallback)]
    assert [type(c) for c in timing.callbacks] == [AtomicEvalCallback, type(timing.callbacks[1])]
    assert isinstance(timing.callbacks[0].eval_env, StepTimingVecEnv)  # the same wrapper chain as the training env
    manager.learn(model)
    manager.save_trained_model(model)

    run = tmp_path / "logs" / "sac" / "ZooToy-pixel-target-v0_1"
    assert manager.save_path == str(run) and (run / "ZooToy-pixel-target-v0.zip").is_file()
    assert list(np.load(run / "evaluations.npz")["timesteps"]) == [100, 200, 300]  # the explicit --eval-freq
    assert sorted(p.name for p in run.glob("rl_model_*_steps.zip")) == [
        "rl_model_150_steps.zip",
        "rl_model_300_steps.zip",
    ]  # the YAML save_freq
    header = (run / "progress.csv").read_text().splitlines()[0].split(",")
    assert {"time/env_s", "time/callbacks_s", "time/act_s", "time/update_s"} <= set(header)
    recorded = yaml.load((run / "ZooToy-pixel-target-v0" / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert recorded["eval_freq"] == 100 and recorded["save_freq"] == 150
    assert manager.resume_command().startswith(f"python -m sb3_core.zoo.train --algo sac --env {TOY_ID} ")
    assert manager.resume_command().endswith(f"-i {run}")
