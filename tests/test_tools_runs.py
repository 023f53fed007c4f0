"""The run-folder layout (sb3_core.zoo.runs): finding run folders, the step of a model, the recorded settings.

Fake folders and zips only: no training, no model is loaded.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest
import yaml

from sb3_core.zoo import runs
from sb3_core.zoo.config_files import ConfigError

ENV = "DCS/cartpole-swingup-clean-v0"
NAME = "DCS-cartpole-swingup-clean-v0"


def _model_zip(path: Path, steps: int) -> Path:
    """A zip with SB3's ``data`` member holding ``num_timesteps``, as ``model.save`` writes it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": steps}))
    return path


def test_run_folders_are_ordered_by_number_and_only_folders_of_that_env_count(tmp_path):
    algo = tmp_path / "coresac"
    for k in (10, 2, 9):
        (algo / f"{NAME}_{k}").mkdir(parents=True)
    (algo / f"{NAME}_11").write_text("a file, not a run")
    (algo / f"{NAME}_x").mkdir()
    (algo / f"{NAME}-other_3").mkdir()  # another env whose name starts with this one's
    (algo / f"{NAME}_9" / "evaluations.npz").write_bytes(b"")
    assert [p.name for p in runs.run_folders(algo, ENV)] == [f"{NAME}_2", f"{NAME}_9", f"{NAME}_10"]
    assert [p.name for p in runs.run_folders(algo, ENV, with_evaluations=True)] == [f"{NAME}_9"]
    assert runs.find_run(tmp_path, "coresac", ENV).name == f"{NAME}_10"  # the newest by number, not by name
    assert runs.find_run(tmp_path, "coresac", ENV, exp_id=2).name == f"{NAME}_2"
    with pytest.raises(ConfigError, match="not found"):
        runs.find_run(tmp_path, "coresac", ENV, exp_id=11)
    with pytest.raises(ConfigError, match="no run of sac"):
        runs.find_run(tmp_path, "sac", ENV)
    assert runs.run_number(algo / f"{NAME}_10") == 10 and runs.run_env_name(algo / f"{NAME}_10") == NAME


def test_the_step_of_a_model_is_its_checkpoint_name_else_the_counter_saved_inside(tmp_path):
    run = tmp_path / f"{NAME}_1"
    final = _model_zip(runs.final_model(run, ENV), 1234)
    checkpoint = _model_zip(run / "rl_model_500_steps.zip", 999)  # the name wins: it is what -i and pruning read
    assert final.name == f"{NAME}.zip"
    assert runs.model_step(final) == runs.saved_step(final) == 1234
    assert runs.model_step(checkpoint) == runs.checkpoint_step(checkpoint) == 500
    (run / "damaged.zip").write_bytes(b"PK\x03\x04 cut off")
    assert runs.model_step(run / "damaged.zip") is None and runs.model_step(run / "missing.zip") is None


def test_recorded_settings_the_command_line_wins_and_foreign_tags_are_refused(tmp_path):
    run = tmp_path / f"{NAME}_1"
    config, args = runs.settings_file(run, ENV, "config.yml"), runs.settings_file(run, ENV, "args.yml")
    config.parent.mkdir(parents=True)
    config.write_text(yaml.dump({"n_timesteps": 5000.0, "env_kwargs": {"height": 64}}))
    args.write_text(yaml.dump({"n_timesteps": -1, "seed": 3, "env": ENV}))  # rl_zoo3's -n default: not given
    assert runs.target_timesteps(run) == 5000
    assert runs.run_settings(run)["seed"] == 3 and runs.run_settings(run)["env_kwargs"] == {"height": 64}
    args.write_text(yaml.dump({"n_timesteps": 8000, "seed": 3}))
    assert runs.target_timesteps(run) == 8000
    args.write_text("seed: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match="os.system"):
        runs.run_settings(run)
