"""A mistake in the config or on the command line ends ``sb3_core.zoo.train`` with one error line that names it."""

from __future__ import annotations

import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import train
from sb3_core.zoo.config_files import ConfigError
from test_zoo_toy_env import TOY_ID, one_torch_thread  # noqa: F401  (fixture)

GOOD = {
    "n_timesteps": 50,
    "policy": "MlpPolicy",
    "buffer_size": 100,
    "learning_starts": 10,
    "batch_size": 8,
    "policy_kwargs": {"net_arch": [8]},
    "env_kwargs": {"height": 8, "width": 8},
}


def _error_line(tmp_path, capsys, entry: dict | None = None, extra: list | None = None, env_id: str = TOY_ID) -> str:
    conf = tmp_path / "conf.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: entry if entry is not None else GOOD}))
    argv = ["--algo", "sac", "--env", env_id, "-conf", str(conf), "-f", str(tmp_path / "logs"), "--eval-freq", "-1"]
    with pytest.raises(SystemExit) as exit_info:
        train.main(argv + (extra or []))
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("sb3_core.zoo.train: error: ")
    return lines[0]


@pytest.mark.parametrize("steps", ["0", "-5", "-1", "1e5", "ten"])
def test_n_timesteps_must_be_a_positive_whole_number(steps, tmp_path, capsys):
    # rl_zoo3 takes any -n below 1 as "not given" and trains the config's n_timesteps.
    line = _error_line(tmp_path, capsys, extra=["-n", steps])
    assert f"-n {steps}: expected a positive whole number of agent steps" in line
    assert not (tmp_path / "logs").exists()  # refused before anything started


def test_unknown_hyperparameter_key(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, {**GOOD, "batch_sizee": 8})
    assert "unknown hyperparameter 'batch_sizee'" in line and "did you mean 'batch_size'" in line


def test_wrong_typed_hyperparameter(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, {**GOOD, "batch_size": "big"})
    assert "'batch_size'" in line and "wrong type" in line and "'big'" in line


def test_learning_rate_written_as_yaml_text(tmp_path, capsys):
    conf_value = {**GOOD, "learning_rate": "3e-4"}  # how YAML reads an unquoted 3e-4
    line = _error_line(tmp_path, capsys, conf_value)
    assert "'learning_rate'" in line and "3.0e-4" in line


def test_wrong_type_from_the_command_line(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, extra=["-params", "gamma:'0.99'"])
    assert "'gamma'" in line and "wrong type" in line


def test_unknown_policy_kwarg(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, {**GOOD, "policy_kwargs": {"net_arc": [8]}})
    assert "policy_kwargs key 'net_arc'" in line and "'net_arch'" in line


def test_unknown_env_kwarg(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, extra=["--env-kwargs", "heigth:8"])
    assert "unknown env kwarg 'heigth'" in line and "'height'" in line


def test_unknown_env_id(tmp_path, capsys):
    line = _error_line(tmp_path, capsys, env_id="DCS/cartpole-swingup-clen-v0")
    assert "unknown env ID 'DCS/cartpole-swingup-clen-v0'" in line and "DCS/cartpole-swingup-clean-v0" in line


def test_env_id_missing_from_the_config(tmp_path, capsys):
    conf = tmp_path / "other.yml"
    conf.write_text(yaml.safe_dump({"Pendulum-v1": GOOD}))
    with pytest.raises(SystemExit):
        train.main(["--algo", "sac", "--env", TOY_ID, "-conf", str(conf), "-f", str(tmp_path)])
    assert f"no entry for env ID '{TOY_ID}'" in capsys.readouterr().err


def test_an_id_missing_from_a_cpu_config_lists_its_ids_and_the_full_config(tmp_path, capsys):
    """The CPU config has 24 of the 162 IDs: the one line names them, and that without -conf the full config (which
    has an entry for every ID) is used; the start leaves no folder."""
    from sb3_core.zoo.config_files import config_dir, read_config
    from sb3_core.zoo.hyperparams import load_hyperparams

    logs = tmp_path / "logs"
    argv = ["--algo", "coresac", "-conf", "coresac-cpu", "--env", "DCS/cheetah-run-dynamic-hard-v0", "-f", str(logs)]
    with pytest.raises(SystemExit) as exit_info:
        train.main(argv)
    assert exit_info.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    ids = sorted(key for key in read_config(str(config_dir() / "coresac-cpu.yml")) if not key.startswith("x-"))
    assert len(ids) == 24 and all("/" in key for key in ids)
    assert "did you mean DCS/cheetah-run-dynamic-medium-v0?" in line
    assert f" It has 24: {', '.join(ids)}." in line
    assert line.endswith(
        f" Dropping -conf uses the full config {config_dir() / 'coresac.yml'}, which has an entry for it."
    )
    assert not logs.exists()
    # The Python API says how to ask for the full config there.
    with pytest.raises(ConfigError, match=r"It has 24: .*\. conf_file=None uses the full config"):
        load_hyperparams("DCS/cheetah-run-dynamic-hard-v0", conf_file="coresac-cpu", check=False)


def test_a_conf_that_is_no_file_packaged_config_or_module_is_one_line(capsys):
    import pytest

    from sb3_core.zoo import train

    with pytest.raises(SystemExit):
        train.main(["--algo", "coresac", "-conf", "coresac-gpu", "--env", "DCS/cartpole-swingup-clean-v0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "-conf coresac-gpu: no such file, packaged config or Python module" in err[0]
    assert "coresac-cpu" in err[0]


def test_a_bad_params_value_is_the_one_line_printed_not_under_the_hyperparameter_dump(capsys):
    import pytest

    from sb3_core.zoo import train

    with pytest.raises(SystemExit):
        train.main(
            [
                "--algo",
                "coresac",
                "-conf",
                "coresac-cpu",
                "--env",
                "DCS/cartpole-swingup-clean-v0",
                "-params",
                "batch_size:-3",
            ]
        )
    captured = capsys.readouterr()
    assert "batch_size" in captured.err and "must be an integer >= 1" in captured.err
    assert "Default hyperparameters" not in captured.out


def test_an_unresolvable_annotation_leaves_the_others_resolved():
    """One name only a type checker imports must not leave every annotation a string (and every check skipped)."""
    from sb3_core.zoo.signatures import _annotations_one_by_one

    def init(a: int, b: NotImportedHere, c: list[int] | None = None):  # noqa: F821
        pass

    assert _annotations_one_by_one(init) == {"a": int, "c": list[int] | None}
