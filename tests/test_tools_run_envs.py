"""The pieces of rl_zoo3 the training tool owns instead of steering (issue 53 item 5): the envs
(:mod:`sb3_core.zoo.run_envs`, built as rl_zoo3's ``create_envs`` builds them, with normalization statistics read
safely), a Python ``-conf`` read without rl_zoo3's whole-mapping ``env_kwargs`` replacement, and the final save."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import yaml
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.vec_env import VecEnvWrapper

import distracting_envs  # noqa: F401  (registers the DCS IDs)
import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from conftest import SMALL_RENDER
from sb3_core.zoo import protocol, train
from sb3_core.zoo.config_files import ConfigError
from test_tools_untrusted_files import Payload
from test_zoo_toy_env import TINY_SAC, TOY_ID, one_torch_thread  # noqa: F401  (fixture)
from train_runs import exit_line, experiment_manager

DCS_ID = "DCS/cartpole-swingup-dynamic-medium-v0"
NAME = "ZooToy-pixel-target-v0"


def _manager(tmp_path: Path, env_id: str, config: Path, **options):  # type: ignore[no-untyped-def]
    return experiment_manager(tmp_path, env_id, config, seed=3, verbose=1, **options)


def _chain(env) -> list[str]:  # type: ignore[no-untyped-def]
    names = []
    while isinstance(env, VecEnvWrapper):
        names.append(type(env).__name__)
        env = env.venv
    return [*names, type(env).__name__]


def test_a_dcs_runs_envs_are_rl_zoo3s_with_the_seeds_of_the_protocol(tmp_path, capsys):
    """Same wrappers, in the same order, and the same first observations as rl_zoo3's create_envs given the seed the
    protocol picks (the training env's own, the evaluation env's offset), on a real DCS ID with frame stacking."""
    manager = _manager(tmp_path, DCS_ID, tmp_path / "unused.yml", env_kwargs=dict(SMALL_RENDER))
    manager.frame_stack = 2
    manager.eval_env_kwargs = {**SMALL_RENDER, "split": "validation"}
    ours = manager.create_envs(1)
    printed = capsys.readouterr().out
    theirs = ExperimentManager.create_envs(manager, 1)
    assert printed == capsys.readouterr().out  # rl_zoo3's lines, printed once for the training env
    assert "Stacking 2 frames" in printed
    assert _chain(ours) == ["StepTimingVecEnv", *_chain(theirs)]
    assert _chain(theirs)[:2] == ["VecTransposeImage", "VecFrameStack"]
    assert np.array_equal(ours.reset(), theirs.reset())

    ours_eval = manager.create_envs(1, eval_env=True)
    assert capsys.readouterr().out == ""  # the evaluation env's wrappers are not listed a second time
    manager.seed = 3 + protocol.EVAL_SEED_OFFSET
    theirs_eval = ExperimentManager.create_envs(manager, 1, eval_env=True)
    assert np.array_equal(ours_eval.reset(), theirs_eval.reset())
    assert not np.array_equal(ours_eval.reset(), ours.reset())  # another seed (and split) than training's
    for env in (ours, theirs, ours_eval, theirs_eval):
        env.close()
    assert os.path.isfile(Path(manager.save_path) / "0.monitor.csv")  # the training env's Monitor file only


def _normalized_run(tmp_path: Path) -> Path:
    conf = tmp_path / "conf.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: {**TINY_SAC, "n_timesteps": 200, "normalize": True}}))
    argv = ["--algo", "sac", "--env", TOY_ID, "-conf", str(conf), "-f", str(tmp_path / "logs"), "--seed", "1"]
    train.main([*argv, "--save-freq", "100", "--eval-freq", "100", "--eval-episodes", "1"])
    return tmp_path / "logs" / "sac" / f"{NAME}_1"


def test_normalization_statistics_are_saved_and_read_back_safely(tmp_path, capsys, marker, one_torch_thread):  # noqa: F811
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_core.zoo.checkpoint import load_vec_normalize
    from sb3_core.zoo.safe_files import UnsafeFileError

    run = _normalized_run(tmp_path)
    stats = run / NAME / "vecnormalize.pkl"
    with open(stats, "rb") as f:
        saved = pickle.load(f)  # the run's own file, as SB3 reads it

    def venv():  # type: ignore[no-untyped-def]  # what the statistics wrap: the run's envs before the transpose
        return make_vec_env(TOY_ID, n_envs=1, env_kwargs=TINY_SAC["env_kwargs"])

    restored = load_vec_normalize(stats, venv())
    assert isinstance(restored, VecNormalize) and restored.obs_rms.count == saved.obs_rms.count > 100
    assert np.array_equal(restored.obs_rms.mean, saved.obs_rms.mean)

    # The run resumes with its statistics (the continuation saves them in its own folder).
    capsys.readouterr()
    train.main(["--algo", "sac", "--env", TOY_ID, "-f", str(tmp_path / "logs"), "-i", str(run), "-n", "300"])
    assert "Loading saved VecNormalize stats" in capsys.readouterr().out
    continuation = run.parent / f"{NAME}_2"
    continued = load_vec_normalize(continuation / NAME / "vecnormalize.pkl", venv())
    assert continued.obs_rms.count > saved.obs_rms.count

    # A vecnormalize.pkl that is not one: refused, and nothing of it runs (rl_zoo3 pickle.load-ed it under -i).
    stats = continuation / NAME / "vecnormalize.pkl"
    stats.write_bytes(pickle.dumps(Payload(marker)))
    with pytest.raises(UnsafeFileError, match="names posix.system"):
        load_vec_normalize(stats, venv())
    capsys.readouterr()
    argv = ["--algo", "sac", "--env", TOY_ID, "-f", str(tmp_path / "logs"), "-i", str(continuation), "-n", "400"]
    line = exit_line(capsys, lambda: train.main(argv))
    assert "vecnormalize.pkl" in line and "posix.system" in line, line
    assert not marker.exists()


def test_a_python_config_merges_env_kwargs_key_by_key_and_is_left_as_it_was(tmp_path, capsys, monkeypatch):
    """A ``-conf`` Python file is read like a YAML one: ``--env-kwargs`` updates its entry's mapping key by key
    (rl_zoo3 replaced it whole) and the module's own mapping is not changed."""
    script = tmp_path / "my_config.py"
    script.write_text(f"hyperparams = {{{TOY_ID!r}: {TINY_SAC!r}}}\n")
    manager = _manager(tmp_path, TOY_ID, script, env_kwargs={"episode_length": 7})
    hyperparams, saved = manager.read_hyperparameters()
    assert hyperparams["env_kwargs"] == {**TINY_SAC["env_kwargs"], "episode_length": 7}
    assert manager.eval_env_kwargs == {**TINY_SAC["env_kwargs"], "episode_length": 7, "split": "validation"}
    assert f"Loading hyperparameters from: {script}" in capsys.readouterr().out

    # A module on the path (rl_zoo3's other kind of Python config): its mapping stays as the module defines it.
    (tmp_path / "my_config_module.py").write_text(script.read_text())
    monkeypatch.syspath_prepend(str(tmp_path))
    manager = _manager(tmp_path, TOY_ID, Path("my_config_module"), env_kwargs={"episode_length": 7})
    assert manager.read_hyperparameters()[0]["env_kwargs"]["episode_length"] == 7
    import my_config_module

    assert my_config_module.hyperparams[TOY_ID] == TINY_SAC

    script.write_text("hyperparams = [1, 2]\n")
    with pytest.raises(ConfigError, match="its hyperparams is a list"):
        _manager(tmp_path, TOY_ID, script).read_hyperparameters()
