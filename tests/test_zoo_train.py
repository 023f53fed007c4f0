"""``sb3_core.zoo.train`` end to end on tiny overrides; ``enjoy``, ``evaluate``, ``plot`` and ``video`` on what it wrote."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import enjoy, evaluate, plot, train, video
from test_zoo_toy_env import (  # noqa: F401  (one_torch_thread: fixture)
    TINY_SAC,
    TOY_EPISODE,
    TOY_ID,
    VALIDATION_EXTRA_STEPS,
    one_torch_thread,
)
from train_runs import train_toy

EPISODE = TOY_EPISODE
STEPS = TINY_SAC["n_timesteps"]

TINY_CORESAC = {
    "n_timesteps": STEPS,
    "policy": "CnnPolicy",
    "buffer_size": 1000,
    "learning_starts": 200,
    "batch_size": 4,
    "sequence_length": 4,
    "train_freq": [1, "episode"],
    "update_ratio": 0.1,
    "policy_kwargs": {
        "net_arch": [16],
        "decoder_sizes": [16],
        "reward_sizes": [16],
        "inverse_dynamics_sizes": [16],
        "features_extractor_kwargs": {
            "crop_size": 20,
            "feature_dim": 8,
            "cnn_channels": 4,
            "gating": True,
            "deterministic_dim": 8,
            "stochastic_dim": 4,
            "obs_mlp_sizes": [8],
            "gru_mlp_sizes": [8],
            "prior_sizes": [8],
            "posterior_sizes": [8],
        },
    },
    "env_kwargs": {"height": 24, "width": 24, "episode_length": EPISODE},
    "eval_env_kwargs": {"split": "validation"},
    "eval_freq": 150,
    "n_eval_episodes": 2,
}


def _train(tmp_path_factory, algo: str, entry: dict, extra: list[str] = ()) -> Path:
    """A seed-1 run of ``entry`` in a new folder; its ``-f`` folder."""
    return train_toy(tmp_path_factory.mktemp(algo), algo, entry, *extra).parent.parent


@pytest.fixture(scope="module")
def sac_logs(tmp_path_factory) -> Path:
    return _train(tmp_path_factory, "sac", TINY_SAC, ["--save-freq", "150"])


@pytest.fixture(scope="module")
def coresac_logs(tmp_path_factory) -> Path:
    pytest.importorskip("sb3_core.core_sac")
    return _train(tmp_path_factory, "coresac", TINY_CORESAC, ["-tb", str(tmp_path_factory.getbasetemp() / "tb")])


@pytest.fixture(scope="module")
def stacked_sac_logs(tmp_path_factory) -> Path:
    """SAC trained on two stacked frames (rl_zoo3's ``frame_stack``), as the pixel SAC configs are."""
    return _train(tmp_path_factory, "sac", {**TINY_SAC, "frame_stack": 2, "n_timesteps": 150, "eval_freq": 150})


def _run(logs: Path, algo: str) -> Path:
    return logs / algo / "ZooToy-pixel-target-v0_1"


def _csv_columns(path: Path) -> set[str]:
    with open(path) as f:
        return set(next(csv.reader(f)))


@pytest.mark.parametrize("algo", ["sac", "coresac"])
def test_train_writes_model_evaluations_and_csv_logs(algo, request):
    run = _run(request.getfixturevalue(f"{algo}_logs"), algo)
    assert (run / "ZooToy-pixel-target-v0.zip").is_file()
    data = np.load(run / "evaluations.npz")
    freq = (TINY_SAC if algo == "sac" else TINY_CORESAC)["eval_freq"]
    assert list(data["timesteps"]) == list(range(freq, STEPS + 1, freq))
    # Evaluation ran on the validation split (longer episodes), training on the train split.
    assert (data["ep_lengths"] == EPISODE + VALIDATION_EXTRA_STEPS).all()
    monitor = (run / "0.monitor.csv").read_text().splitlines()[2:]
    assert monitor and all(int(row.split(",")[1]) == EPISODE for row in monitor)
    columns = _csv_columns(run / "progress.csv")
    expected = {
        "train/critic_loss",
        "train/actor_loss",
        "time/fps",
        "time/env_s",
        "time/act_s",
        "time/callbacks_s",
        "time/update_s",
        "time/env_ms_per_step",
    }
    assert expected <= columns
    # SAC's train() is timed whole (it reports no phases); CoReSAC's sampling comes from its update observers.
    assert ("time/sample_s" in columns) == (algo == "coresac")
    if algo == "coresac":
        losses = {"model_loss", "contrastive_loss", "kl_loss", "reward_loss", "inverse_dynamics_loss", "ent_coef_loss"}
        assert {f"train/{name}" for name in losses} <= columns
        assert {"time/world_model_s", "time/critic_s", "time/actor_s"} <= columns
    settings = yaml.load((run / "ZooToy-pixel-target-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert dict(settings)["eval_env_kwargs"]["split"] == "validation"


def test_coresac_losses_reach_tensorboard(coresac_logs, tmp_path_factory):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = list((tmp_path_factory.getbasetemp() / "tb").rglob("events.out.tfevents.*"))
    assert events
    tags = set()
    for path in events:
        accumulator = EventAccumulator(str(path))
        accumulator.Reload()
        tags |= set(accumulator.Tags()["scalars"])
    assert {"train/contrastive_loss", "train/critic_loss", "train/actor_loss", "time/fps", "time/update_s"} <= tags


def test_sac_checkpoints_are_resumable_files(sac_logs):
    run = _run(sac_logs, "sac")
    assert (run / "rl_model_150_steps.zip").is_file() and (run / "rl_model_300_steps.zip").is_file()
    # One resumable state per run: a finished run's is its final model's (the replay buffer and RNG states after
    # the last update, under rl_zoo3's --save-replay-buffer name); the checkpoints keep their models only.
    assert (run / "replay_buffer.pkl").is_file() and (run / "rng_state.pkl").is_file()
    assert not list(run.glob("rl_model_replay_buffer_*")) and not list(run.glob("rl_model_rng_state_*"))


@pytest.mark.parametrize("algo", ["sac", "coresac"])
def test_enjoy_loads_the_model(algo, request, capsys):
    logs = request.getfixturevalue(f"{algo}_logs")
    steps = str(2 * EPISODE)
    enjoy.main(["--algo", algo, "--env", TOY_ID, "-f", str(logs), "--exp-id", "1", "--no-render", "-n", steps])
    out = capsys.readouterr().out
    assert out.count(f"Episode Length {EPISODE}") == 2


@pytest.mark.parametrize("algo", ["sac", "coresac"])
def test_evaluate_prints_mean_stderr_and_a_json_line(algo, request, capsys):
    logs = request.getfixturevalue(f"{algo}_logs")
    evaluate.run(["--algo", algo, "--env", TOY_ID, "-f", str(logs), "-n", "3"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert "(validation split), 3 episodes:" in lines[-2] and "±" in lines[-2]
    record = json.loads(lines[-1])
    assert record["n_episodes"] == 3 and record["split"] == "validation" and record["num_timesteps"] == STEPS
    assert record["lengths"] == [EPISODE + VALIDATION_EXTRA_STEPS] * 3
    returns = np.array(record["returns"])
    assert record["mean"] == pytest.approx(returns.mean(), abs=1e-3)
    assert record["stderr"] == pytest.approx(returns.std(ddof=1) / np.sqrt(3), abs=1e-3)
    evaluate.run(["--algo", algo, "--env", TOY_ID, "-f", str(logs), "-n", "1", "--split", "train"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["lengths"] == [EPISODE]


def test_plot_writes_a_png_of_mean_and_stderr_across_runs(sac_logs, coresac_logs, tmp_path):
    import matplotlib.image

    runs = [str(_run(sac_logs, "sac")), str(_run(coresac_logs, "coresac"))]
    out = plot.run([*runs, "-o", str(tmp_path / "c.png"), "--csv", str(tmp_path / "c.csv")])
    image = matplotlib.image.imread(out)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    rows = list(csv.DictReader(open(tmp_path / "c.csv")))
    assert {row["label"] for row in rows} == {f"sac {TOY_ID}", f"coresac {TOY_ID}"}


def test_plot_aggregates_seeds_in_environment_steps(tmp_path):
    """Two fake seeds of a DCS run (action repeat 8): x is agent steps x 8, the band is the s.e. across seeds."""
    runs = []
    for k, offset in ((1, 0.0), (2, 10.0)):
        run = tmp_path / "coresac" / f"DCS-cartpole-swingup-clean-v0_{k}"
        run.mkdir(parents=True)
        results = np.array([[1.0, 3.0], [5.0, 7.0]]) + offset
        np.savez(run / "evaluations.npz", timesteps=np.array([100, 200]), results=results, ep_lengths=np.ones((2, 2)))
        runs.append(plot.load_run(run))
    curve = plot.aggregate(runs, "x")
    assert list(curve.env_steps) == [800, 1600]
    assert list(curve.mean) == [7.0, 11.0]
    assert curve.stderr[0] == pytest.approx(np.std([2.0, 12.0], ddof=1) / np.sqrt(2))


def test_video_shows_the_agents_input_and_gating_mask(coresac_logs, tmp_path):
    import imageio.v2 as imageio

    gif = str(tmp_path / "ep.gif")
    out = video.run(["--algo", "coresac", "--env", TOY_ID, "-f", str(coresac_logs), "-o", gif, "-n", "5"])
    frames = imageio.mimread(out)
    assert frames[0].shape[0] == video.MIN_HEIGHT
    # three square panels at 240 rows: camera, observation, gating mask
    assert frames[0].shape[1] == 3 * video.MIN_HEIGHT


def test_evaluate_and_video_stack_frames_as_the_run_was_trained(stacked_sac_logs, tmp_path, capsys):
    import imageio.v2 as imageio

    from sb3_core.zoo.runs import run_settings

    run = _run(stacked_sac_logs, "sac")
    assert run_settings(run)["frame_stack"] == 2
    record = evaluate.run(["--algo", "sac", "--env", TOY_ID, "-f", str(stacked_sac_logs), "-n", "2", "--no-progress"])
    assert record["lengths"] == [EPISODE + VALIDATION_EXTRA_STEPS] * 2
    out = video.run(
        ["--algo", "sac", "--env", TOY_ID, "-f", str(stacked_sac_logs), "-o", str(tmp_path / "s.gif"), "-n", "3"]
    )
    frames = imageio.mimread(out)
    assert len(frames) == 3 and frames[0].shape[-1] == 3  # the newest of the stacked frames, as RGB


def test_train_coresac_on_a_dcs_id(tmp_path):
    """The real thing, tiny: a DCS ID through the packaged coresac-cpu entry with small overrides."""
    pytest.importorskip("sb3_core.core_sac")
    logs = tmp_path / "logs"
    overrides = ["learning_starts:150", "batch_size:2", "sequence_length:4", "update_ratio:0.05"]
    env_kwargs = ["height:40", "width:40", "render_height:40", "render_width:40"]
    train.main(
        [
            "--algo",
            "coresac",
            "-conf",
            "coresac-cpu",
            "--env",
            "DCS/cartpole-swingup-dynamic-medium-v0",
            "-f",
            str(logs),
            "-n",
            "250",
            "--eval-freq",
            "250",
            "--eval-episodes",
            "1",
            "--save-freq",
            "250",
            "--seed",
            "0",
            "-params",
            *overrides,
            "policy_kwargs:dict(net_arch=[16],features_extractor_kwargs=dict(crop_size=32))",
            "--env-kwargs",
            *env_kwargs,
        ]
    )
    run = logs / "coresac" / "DCS-cartpole-swingup-dynamic-medium-v0_1"
    assert list(np.load(run / "evaluations.npz")["timesteps"]) == [250]
    # The checkpoint's model stays; the finished run's resumable state is its final model's.
    assert (run / "rl_model_250_steps.zip").is_file() and (run / "replay_buffer.pkl").is_file()
    args_yml = run / "DCS-cartpole-swingup-dynamic-medium-v0" / "args.yml"
    settings = yaml.load(args_yml.read_text(), Loader=yaml.UnsafeLoader)
    # --env-kwargs updated the YAML's mapping key by key: render_quality "fast" from the config survived.
    sizes = {"height": 40, "width": 40, "render_height": 40, "render_width": 40}
    assert settings["env_kwargs"] == {**sizes, "render_quality": "fast"}
    assert settings["eval_env_kwargs"] == {**settings["env_kwargs"], "split": "validation"}


def test_progress_csv_has_a_row_with_the_timing_breakdown_after_the_first_episode(tmp_path_factory):
    """SB3 writes its first row after 4 episodes; a slow task (the door's 500-step episodes) must not wait for it."""
    import csv

    logs = _train(
        tmp_path_factory,
        "coresac",
        {**TINY_CORESAC, "n_timesteps": 3 * EPISODE, "learning_starts": 10, "eval_freq": -1},
    )
    with open(_run(logs, "coresac") / "progress.csv", newline="") as f:
        rows = [row for row in csv.DictReader(f) if row.get("time/total_timesteps")]
    steps = [int(row["time/total_timesteps"]) for row in rows]
    assert steps[:2] == [EPISODE, 2 * EPISODE], steps  # a row after each of the first episodes' updates
    assert rows[0]["time/update_ms_per_grad_step"] and rows[0]["train/contrastive_loss"]


def test_rl_zoo3_is_left_as_it_was(sac_logs):
    """train.main hands rl_zoo3 a manager of ours for its call only."""
    import rl_zoo3.exp_manager
    import rl_zoo3.train

    assert rl_zoo3.train.ExperimentManager is rl_zoo3.exp_manager.ExperimentManager
