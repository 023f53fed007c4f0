"""Files from someone else run none of their code: a run folder's YAML, -params and policy_kwargs strings, a model
zip's pickled entries, and a checkpoint's replay buffer and RNG state pickles.

Each payload writes a marker file when it runs. Every test first shows that the payload is live (the loader the
tools used before runs it), then that the tool refuses it, or reads around it, and the marker never appears.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import cloudpickle
import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core import CoReSAC
from sb3_core.save_util import safe_custom_objects
from sb3_core.zoo import evaluate, plot, sweep, train, video
from sb3_core.zoo.safe_files import UnsafeFileError, load_pickle, load_yaml, parse_literal
from test_zoo_toy_env import TOY_ID
from train_runs import NAME, TINY, TOY_PACKAGE, exit_line, toy_argv, train_toy, write_conf


class Payload:
    """Unpickling this runs ``touch marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def coresac_run(tmp_path_factory) -> Path:
    """A finished tiny CoReSAC run with a checkpoint (model, replay buffer, RNG state) and its final state."""
    root = tmp_path_factory.mktemp("untrusted")
    extra = ["--save-freq", "120", "--eval-freq", "80", "--eval-episodes", "1"]
    return train_toy(root, "coresac", {**TINY["coresac"], "n_timesteps": 160}, *extra)


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "logs" / "coresac" / run.name
    shutil.copytree(run, copy)
    return copy


def _resume(run: Path, tmp_path: Path, *extra: str) -> None:
    """``train -i RUN`` (CoReSAC, in this process) into a new ``-f`` folder, ``tmp_path/more``."""
    train.main(toy_argv("coresac", tmp_path / "more", "-i", str(run), *extra))


# ------------------------------------------------------------------------------------------------ YAML
def _yaml_payload(path: Path, marker: Path) -> None:
    """Add a key whose value is a call of os.system, in the file's own layout (rl_zoo3's OrderedDict of pairs)."""
    text, tag = path.read_text(), f"!!python/object/apply:os.system ['touch {marker}']"
    if text.startswith("!!python/object/apply:collections.OrderedDict"):
        path.write_text(text + f"  - - evil\n    - {tag}\n")
    else:
        path.write_text(text + f"evil: {tag}\n")


def test_the_yaml_payload_is_live_under_the_full_loader(tmp_path, marker):
    path = tmp_path / "config.yml"
    path.write_text("gamma: 0.99\n")
    _yaml_payload(path, marker)
    yaml.load(path.read_text(), Loader=yaml.UnsafeLoader)
    assert marker.exists()


def test_run_yaml_keeps_rl_zoo3s_ordered_dicts_and_refuses_other_tags(coresac_run, tmp_path, marker):
    config = load_yaml(coresac_run / NAME / "config.yml")
    assert config["batch_size"] == TINY["coresac"]["batch_size"]
    path = tmp_path / "config.yml"
    shutil.copy(coresac_run / NAME / "config.yml", path)
    _yaml_payload(path, marker)
    with pytest.raises(UnsafeFileError, match="python/object/apply:os.system"):
        load_yaml(path)
    assert not marker.exists()


@pytest.mark.parametrize("tool", ["plot", "evaluate", "video", "train -i"])
def test_tools_reading_a_run_folder_refuse_a_yaml_payload_in_one_line(tool, coresac_run, tmp_path, marker, capsys):
    run = _copy(coresac_run, tmp_path)
    _yaml_payload(run / NAME / ("args.yml" if tool == "plot" else "config.yml"), marker)
    folder = str(run.parent.parent)
    calls = {
        "plot": lambda: plot.main([str(run), "-o", str(tmp_path / "curve.png")]),
        "evaluate": lambda: evaluate.main(["--env", TOY_ID, "-f", folder, "-n", "1", "--no-progress"]),
        "video": lambda: video.main(["--env", TOY_ID, "-f", folder, "-o", str(tmp_path / "v.mp4"), "--no-progress"]),
        "train -i": lambda: _resume(run, tmp_path),
    }
    line = exit_line(capsys, calls[tool])
    assert "os.system" in line and "read as data" in line
    assert not marker.exists()


def test_train_i_refuses_an_unsafe_args_yml_rather_than_draw_a_new_seed(coresac_run, tmp_path, marker, capsys):
    run = _copy(coresac_run, tmp_path)
    args = run / NAME / "args.yml"
    _yaml_payload(args, marker)
    more = tmp_path / "more"
    line = exit_line(capsys, lambda: _resume(run, tmp_path))
    assert str(args) in line and "os.system" in line and "read as data" in line
    assert not marker.exists() and not more.exists()  # refused before anything was started
    # A folder without args.yml: the new seed is said, not drawn in silence.
    args.unlink()
    from sb3_core.zoo.train import keep_run_seed

    assert keep_run_seed(["-i", str(run)], None, args) == ["-i", str(run)]
    assert f"no {args}: the run's seed is unknown, so a new one is drawn" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------ bounded YAML
#: Nine levels of nine aliases each: 9**9 (387 million) strings once expanded, from a file of 400 bytes.
ALIAS_BOMB = (
    "\n".join(
        ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
        + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]
    )
    + "\n"
)


@pytest.mark.parametrize(
    "text, refusal",
    [
        (ALIAS_BOMB, "more than 100,000 values once its aliases are expanded"),
        ("a: &a [1, *a]\n", "an alias refers to a value that holds it"),
        ("[" * 200_000 + "]" * 200_000, "nested deeper than 100 levels"),  # yaml's scanner alone: quadratic
        ("- " * 150 + "x\n", "nested deeper than 100 levels"),  # block nesting: yaml's composer recurses per level
        # Within the bound as written, past it through aliases:
        ("a: &a " + "[" * 60 + "1" + "]" * 60 + "\nb: &b " + "[" * 60 + "*a" + "]" * 60 + "\n", "nested deeper"),
    ],
)
def test_yaml_past_its_value_or_depth_bound_is_refused_before_it_is_built(text, refusal, tmp_path):
    path = tmp_path / "config.yml"
    path.write_text(text)
    with pytest.raises(UnsafeFileError, match=refusal) as refused:
        load_yaml(path)
    assert str(refused.value).startswith(f"{path}: ") and "\n" not in str(refused.value)


def test_yaml_within_its_bounds_reads_with_its_aliases(tmp_path):
    path = tmp_path / "config.yml"
    path.write_text("net: &net [64, 64]\nactor: *net\ncritic: *net\nsizes: [" + ", ".join(["1"] * 50_000) + "]\n")
    data = load_yaml(path)
    assert data["actor"] == data["critic"] == [64, 64] and len(data["sizes"]) == 50_000


def test_a_yaml_file_past_the_size_bound_is_refused_unread(tmp_path, monkeypatch):
    from sb3_core.zoo import safe_files

    monkeypatch.setattr(safe_files, "MAX_YAML_BYTES", 1000)  # the real bound (4 MiB) takes a minute to parse
    path = tmp_path / "grid.yml"
    path.write_text("x: " + "y" * 1000 + "\n")
    with pytest.raises(UnsafeFileError, match="larger than"):
        load_yaml(path)
    path.write_text("x: " + "y" * 900 + "\n")
    assert load_yaml(path) == {"x": "y" * 900}


@pytest.mark.parametrize("tool", ["plot", "evaluate", "video", "enjoy", "train -i", "train -conf", "sweep --grid"])
def test_every_tool_refuses_an_alias_bomb_in_one_line(tool, coresac_run, tmp_path, capsys):
    from sb3_core.zoo import enjoy

    run = _copy(coresac_run, tmp_path)
    (run / NAME / "config.yml").write_text(ALIAS_BOMB)
    bomb = tmp_path / "bomb.yml"
    bomb.write_text(ALIAS_BOMB)
    folder = str(run.parent.parent)
    calls = {
        "plot": lambda: plot.main([str(run), "-o", str(tmp_path / "curve.png")]),
        "evaluate": lambda: evaluate.main(["--env", TOY_ID, "-f", folder, "-n", "1", "--no-progress"]),
        "video": lambda: video.main(["--env", TOY_ID, "-f", folder, "-o", str(tmp_path / "v.mp4"), "--no-progress"]),
        "enjoy": lambda: enjoy.main(
            [
                "--algo",
                "coresac",
                "--env",
                TOY_ID,
                "-f",
                folder,
                "--exp-id",
                "1",
                "-n",
                "3",
                "--no-render",
                *TOY_PACKAGE,
            ]
        ),
        "train -i": lambda: _resume(run, tmp_path),
        "train -conf": lambda: train.main(toy_argv("sac", tmp_path / "more", "-conf", str(bomb))),
        "sweep --grid": lambda: sweep.run(["-f", str(tmp_path / "s"), "--grid", str(bomb), "--dry-run"]),
    }
    line = exit_line(capsys, calls[tool])
    assert "alias bomb" in line and str(bomb if tool in ("train -conf", "sweep --grid") else run) in line, line


# ------------------------------------------------------------------------------------------------ values
def test_literals_are_read_and_code_is_refused(marker):
    import torch.nn as nn

    assert parse_literal("dict(net_arch=[64, 64], activation_fn=nn.ReLU)") == {
        "net_arch": [64, 64],
        "activation_fn": nn.ReLU,
    }
    assert parse_literal("-3e-4") == -3e-4 and parse_literal("'joint'") == "joint" and parse_literal("(1, 'episode')")
    for text in (
        f"__import__('os').system('touch {marker}') or 0.99",
        "open('x')",
        "nn.Module.__subclasses__()",
        "[x for x in ()]",
        "gamma",
    ):
        with pytest.raises(UnsafeFileError, match="is not a literal value"):
            parse_literal(text)
    assert not marker.exists()


@pytest.mark.parametrize("option", ["-params", "--env-kwargs", "--eval-env-kwargs"])
def test_train_reads_key_value_options_as_data(option, tmp_path, marker, capsys):
    payload = f"gamma:__import__('os').system('touch {marker}') or 0.99"
    line = exit_line(capsys, lambda: train.main(toy_argv("sac", tmp_path, option, payload)))
    assert option in line and "is not a literal value" in line
    assert not marker.exists()


def test_train_passes_parsed_params_to_the_run(tmp_path):
    conf = write_conf(tmp_path, {**TINY["sac"], "n_timesteps": 40})
    train.main(
        [
            *toy_argv("sac", tmp_path / "logs", "-conf", str(conf)),
            "--seed",
            "0",
            "-params",
            "gamma:0.9",
            "policy_kwargs:dict(net_arch=[8], activation_fn=nn.Tanh)",
            "--env-kwargs",
            "height:8",
            "--eval-freq",
            "-1",
        ]
    )
    run = tmp_path / "logs" / "sac" / f"{NAME}_1"
    config, args = load_yaml(run / NAME / "config.yml"), load_yaml(run / NAME / "args.yml")
    assert config["gamma"] == 0.9 and args["hyperparams"]["gamma"] == 0.9 and args["env_kwargs"]["height"] == 8
    from stable_baselines3 import SAC

    trained = SAC.load(run / f"{NAME}.zip")
    assert trained.gamma == 0.9 and type(trained.policy.actor.latent_pi[1]).__name__ == "Tanh"


def test_a_policy_kwargs_string_in_a_config_is_read_as_data(tmp_path, marker, capsys):
    entry = {**TINY["sac"], "policy_kwargs": f"__import__('os').system('touch {marker}')"}
    conf = write_conf(tmp_path, entry)
    line = exit_line(capsys, lambda: train.main(toy_argv("sac", tmp_path / "logs", "-conf", str(conf))))
    assert "policy_kwargs" in line and "is not a literal value" in line
    assert not marker.exists()


def test_sweep_reads_params_and_grid_policy_kwargs_as_data(tmp_path, marker, capsys):
    payload = f"__import__('os').system('touch {marker}')"
    with pytest.raises(SystemExit):
        sweep.run(
            ["-f", str(tmp_path / "s"), "--algo", "sac", "--env", TOY_ID, "-params", f"gamma:{payload}", "--dry-run"]
        )
    assert "is not a literal value" in capsys.readouterr().err
    conf = write_conf(tmp_path, TINY["sac"])
    grid = tmp_path / "grid.yml"
    grid.write_text(
        yaml.safe_dump(
            {
                "envs": [TOY_ID],
                "variants": {"sac": {"algo": "sac", "conf": str(conf), "params": {"policy_kwargs": payload}}},
            }
        )
    )
    with pytest.raises(SystemExit):
        sweep.run(["-f", str(tmp_path / "s"), "--grid", str(grid), "--dry-run"])
    assert "policy_kwargs" in capsys.readouterr().err
    assert not marker.exists()


# ------------------------------------------------------------------------------------------------ model zips
def _zip_with_payload(model: Path, out: Path, marker: Path, keys: tuple[str, ...]) -> Path:
    with zipfile.ZipFile(model) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                for key in keys:
                    data[key][":serialized:"] = base64.b64encode(cloudpickle.dumps(Payload(marker))).decode()
                content = json.dumps(data).encode()
            target.writestr(item, content)
    return out


def test_the_zip_payload_is_live_under_sb3s_load(coresac_run, tmp_path, marker):
    from stable_baselines3.common.save_util import load_from_zip_file

    evil = _zip_with_payload(coresac_run / f"{NAME}.zip", tmp_path / "evil.zip", marker, ("policy_class",))
    load_from_zip_file(evil)
    assert marker.exists()


def test_a_model_zip_loads_and_acts_without_unpickling_any_entry(coresac_run, tmp_path, marker):
    import numpy as np

    keys = ("policy_class", "observation_space", "action_space", "lr_schedule", "_last_obs", "replay_buffer_class")
    evil = _zip_with_payload(coresac_run / f"{NAME}.zip", tmp_path / "evil.zip", marker, keys)
    model = CoReSAC.load(evil, custom_objects=safe_custom_objects(evil, CoReSAC), buffer_size=10)
    reference = CoReSAC.load(coresac_run / f"{NAME}.zip", buffer_size=10)
    obs = np.random.default_rng(0).integers(0, 256, (1, *reference.observation_space.shape), dtype=np.uint8)
    start = np.ones(1, dtype=bool)
    assert np.array_equal(
        model.predict(obs, episode_start=start, deterministic=True)[0],
        reference.predict(obs, episode_start=start, deterministic=True)[0],
    )
    assert model.observation_space == reference.observation_space
    assert not marker.exists()


@pytest.mark.parametrize("tool", ["evaluate", "video"])
def test_acting_tools_load_a_model_zip_without_unpickling(tool, coresac_run, tmp_path, marker, capsys):
    evil = _zip_with_payload(coresac_run / f"{NAME}.zip", coresac_run / "evil.zip", marker, ("policy_class",))
    try:
        if tool == "evaluate":
            evaluate.main(["--env", TOY_ID, "--model", str(evil), "-n", "1", "--no-progress"])
        else:
            video.main(["--env", TOY_ID, "--model", str(evil), "-o", str(tmp_path / "v.mp4"), "--no-progress"])
    finally:
        evil.unlink()
    assert not marker.exists()


def test_a_zip_naming_a_class_the_algorithm_does_not_have_is_refused(coresac_run, tmp_path):
    data_path = tmp_path / "other.zip"
    with zipfile.ZipFile(coresac_run / f"{NAME}.zip") as source, zipfile.ZipFile(data_path, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                data["policy_class"]["__module__"] = "os"
                content = json.dumps(data).encode()
            target.writestr(item, content)
    from sb3_core.model_file import ModelFileError

    with pytest.raises(ModelFileError, match="policy_class is os"):
        safe_custom_objects(data_path, CoReSAC)


@pytest.mark.parametrize("entry", ["policy.pth", "pytorch_variables.pth"])
@pytest.mark.parametrize("tool", ["evaluate", "train -i"])
def test_a_state_dict_payload_is_refused_in_one_line_naming_the_entry(
    entry, tool, coresac_run, tmp_path, marker, capsys
):
    import torch as th

    run = _copy(coresac_run, tmp_path)
    model = run / f"{NAME}.zip"
    with zipfile.ZipFile(coresac_run / f"{NAME}.zip") as source, zipfile.ZipFile(model, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == entry:
                buffer = io.BytesIO()
                th.save({"weights": Payload(marker)}, buffer)  # torch.load(weights_only=False) would run it
                content = buffer.getvalue()
            target.writestr(item, content)
    calls = {
        "evaluate": lambda: evaluate.main(["--env", TOY_ID, "-f", str(run.parent.parent), "-n", "1", "--no-progress"]),
        "train -i": lambda: _resume(model, tmp_path, "-n", "200"),
    }
    line = exit_line(capsys, calls[tool])
    assert f"{model}: {entry} names posix.system" in line and "weights-only load refused it" in line, line
    assert not marker.exists()


# ------------------------------------------------------------------------------------------------ resume pickles
@pytest.mark.parametrize("which", ["rng_state", "replay_buffer"])
def test_resume_refuses_a_pickle_payload_and_runs_none_of_it(which, coresac_run, tmp_path, marker, capsys):
    run = _copy(coresac_run, tmp_path)
    target = run / f"{which}.pkl"  # the finished run's resumable state, what -i RUN resumes from
    assert target.is_file()
    assert load_pickle(target, which) is not None  # the real file passes
    with open(target, "wb") as f:
        pickle.dump(Payload(marker), f)
    with open(target, "rb") as f:  # live under pickle.load ...
        pickle.load(f)
    assert marker.exists()
    marker.unlink()
    line = exit_line(capsys, lambda: _resume(run, tmp_path, "-n", "200"))
    assert "posix.system" in line or "os.system" in line
    assert "refusing to unpickle" in line
    assert not marker.exists()


@pytest.mark.parametrize("which", ["rng_state", "replay_buffer"])
def test_resume_refuses_a_file_that_is_no_pickle_in_one_line(which, coresac_run, tmp_path, capsys):
    run = _copy(coresac_run, tmp_path)
    target = run / f"{which}.pkl"
    target.unlink()
    target.symlink_to("/etc/passwd")  # text: pickle stops at a stack underflow
    line = exit_line(capsys, lambda: _resume(run, tmp_path, "-n", "200"))
    assert f"{target}: not a" in line and "pickle (UnpicklingError" in line and "cannot resume from it" in line, line


def test_resume_refuses_an_rng_state_without_its_step_in_one_line(coresac_run, tmp_path, capsys):
    run = _copy(coresac_run, tmp_path)
    with open(run / "rng_state.pkl", "wb") as f:
        pickle.dump([1, 2, 3], f)  # data the allow-list passes, but no RNG state
    line = exit_line(capsys, lambda: _resume(run, tmp_path, "-n", "200"))
    assert f"{run / 'rng_state.pkl'}: not an RNG state (no num_timesteps in it)" in line, line


def test_a_python_config_without_hyperparams_is_one_line(tmp_path, capsys):
    line = exit_line(capsys, lambda: train.main(toy_argv("sac", tmp_path / "logs", "-conf", "this")))
    assert line.startswith("sb3_core.zoo.train: error: -conf this: cannot read its hyperparams"), line
    assert "has no attribute 'hyperparams'" in line


def test_enjoy_loads_a_model_zip_without_unpickling_and_refuses_a_yaml_payload(coresac_run, tmp_path, marker, capsys):
    from sb3_core.zoo import enjoy

    run = _copy(coresac_run, tmp_path)
    _zip_with_payload(coresac_run / f"{NAME}.zip", run / f"{NAME}.zip", marker, ("policy_class", "lr_schedule"))
    argv = [
        "--algo",
        "coresac",
        "--env",
        TOY_ID,
        "-f",
        str(tmp_path / "logs"),
        "--exp-id",
        "1",
        "-n",
        "3",
        "--no-render",
        *TOY_PACKAGE,
    ]
    enjoy.main(argv)
    assert not marker.exists()
    _yaml_payload(run / NAME / "config.yml", marker)
    line = exit_line(capsys, lambda: enjoy.main(argv))
    assert "os.system" in line and "read as data" in line
    assert not marker.exists()
