"""Command-line hyperparameters are checked like the YAML ones, and an error names where the value was written."""

from __future__ import annotations

import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import train
from test_zoo_toy_env import TOY_ID
from train_runs import TINY


def _error_line(tmp_path, capsys, *extra: str) -> str:
    conf = tmp_path / "coresac-tiny.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: {**TINY["coresac"], "n_timesteps": 10}}))
    argv = ["--algo", "coresac", "--env", TOY_ID, "-conf", str(conf), "-f", str(tmp_path / "logs"), *extra]
    with pytest.raises(SystemExit) as exit_info:
        train.main(argv)
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("sb3_core.zoo.train: error: ")
    assert not list((tmp_path / "logs").rglob("*.yml")), "a run folder was left behind"
    return lines[0]


def test_wrong_type_in_params_is_caught_before_the_algorithm_sees_it(tmp_path, capsys):
    # CoReSAC's signature has an annotation typing cannot resolve; the others must still be checked.
    line = _error_line(tmp_path, capsys, "-params", 'batch_size:"abc"')
    assert "'batch_size'" in line and "expected int" in line and "'abc'" in line
    assert "from -params" in line and "coresac-tiny.yml" not in line


def test_unknown_key_in_params_is_not_blamed_on_the_config_file(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, "-params", "batch_sise:8")
    assert "unknown hyperparameter 'batch_sise'" in line and "did you mean 'batch_size'" in line
    assert "from -params" in line and "coresac-tiny.yml" not in line


def test_params_value_that_is_not_python(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, "-params", "policy:CnnPolicyy")
    assert "-params policy:CnnPolicyy" in line and "is not a literal value" in line and "quotes" in line


def test_env_kwarg_typo_on_the_command_line_names_the_flag(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, "--env-kwargs", "heigth:8")
    assert "unknown env kwarg 'heigth'" in line and "from --env-kwargs" in line and "coresac-tiny.yml" not in line


def test_wrong_type_in_the_yaml_still_names_the_file(tmp_path, capsys):
    conf = tmp_path / "bad.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: {**TINY["coresac"], "n_timesteps": 10, "sequence_length": "long"}}))
    with pytest.raises(SystemExit):
        train.main(["--algo", "coresac", "--env", TOY_ID, "-conf", str(conf), "-f", str(tmp_path / "logs")])
    line = capsys.readouterr().err.strip()
    assert "'sequence_length'" in line and "expected int" in line and "bad.yml" in line


@pytest.mark.parametrize(
    ("item", "accepted"),
    [("gamma:1.5", "a number in [0, 1]"), ("learning_rate:0", "> 0")],
)
def test_out_of_range_params_value_fails_before_any_env_is_built(tmp_path, capsys, monkeypatch, item, accepted):
    import rl_zoo3.exp_manager

    built = []
    original = rl_zoo3.exp_manager.ExperimentManager.create_envs
    manager = rl_zoo3.exp_manager.ExperimentManager
    monkeypatch.setattr(manager, "create_envs", lambda self, *a, **k: built.append(1) or original(self, *a, **k))
    line = _error_line(tmp_path, capsys, "-params", item)
    key, _, value = item.partition(":")
    assert f"'{key}'" in line and "from -params" in line and accepted in line and f"got {value}" in line
    assert built == [], "an env was built before the value was checked"


def test_a_crop_larger_than_the_frames_fails_before_any_env_is_built(tmp_path, capsys):
    """RADSAC's crop_size (and CoReSAC's, in policy_kwargs) against the config's frame size: one line, no env."""
    for algo, conf, item in (
        ("radsac", "radsac-cpu", "crop_size:90"),
        ("coresac", "coresac-cpu", "policy_kwargs:dict(features_extractor_kwargs=dict(crop_size=70))"),
    ):
        with pytest.raises(SystemExit):
            train.main(
                [
                    "--algo",
                    algo,
                    "-conf",
                    conf,
                    "--env",
                    "DCS/cartpole-swingup-clean-v0",
                    "-f",
                    str(tmp_path / "logs"),
                    "-params",
                    item,
                ]
            )
        line = capsys.readouterr().err.strip()
        assert "crop_size (from -params) must be in [1, 64] for the 64x64 frames" in line, line
        assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").rglob("*.zip"))


@pytest.mark.parametrize(
    ("item", "expected"),
    [
        ("sequence_length:1", "sequence_length must be at least 2 (one transition), got 1 (from -params)"),
        (
            "reconstruction_coef:2.0",
            "reconstruction_coef=2.0 would do nothing: representation_loss='contrastive' has no reconstruction term",
        ),
        ("kl_balance:1.5", "kl_balance must be in [0, 1]"),
        # CoReSAC's own check, not the tools' range of SB3's batch_size: the option is checked once, where defined.
        ("batch_size:-3", "batch_size must be an integer >= 1 (the number of sequences), got -3 (from -params)"),
    ],
)
def test_the_algorithms_own_option_check_runs_before_any_env_is_built(tmp_path, capsys, monkeypatch, item, expected):
    """The CLI's early check calls CoReSAC.check_options (the constructor's check): same message, and the source."""
    import rl_zoo3.exp_manager

    built = []
    manager = rl_zoo3.exp_manager.ExperimentManager
    original = manager.create_envs
    monkeypatch.setattr(manager, "create_envs", lambda self, *a, **k: built.append(1) or original(self, *a, **k))
    line = _error_line(tmp_path, capsys, "-params", item)
    assert expected in line and "(from -params)" in line, line
    assert built == [], "an env was built before the option was checked"
