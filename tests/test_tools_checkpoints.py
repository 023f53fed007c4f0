"""A checkpoint's files: a save killed or interrupted mid-write, a manifest naming a file outside the state, a full
disk: the newest complete checkpoint stays loadable and is the one ``-i`` finds."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from test_zoo_toy_env import TOY_ID
from train_runs import environ


def _sac_after_20_steps():  # type: ignore[no-untyped-def]
    """A tiny SAC on 10-step toy episodes, trained 20 steps: a replay buffer and RNG state to checkpoint."""
    import gymnasium as gym
    from stable_baselines3 import SAC

    env = gym.make(TOY_ID, height=8, width=8, episode_length=10)
    model = SAC("MlpPolicy", env, buffer_size=500, learning_starts=10, batch_size=8, policy_kwargs={"net_arch": [16]})
    model.learn(20)
    return model


_KILLED_MID_SAVE = """
import io, sys, time
import gymnasium as gym
import test_zoo_toy_env
from stable_baselines3 import SAC
from sb3_core.zoo.checkpoint import save_checkpoint

folder = sys.argv[1]
env = gym.make(test_zoo_toy_env.TOY_ID, height=8, width=8, episode_length=10)
model = SAC("MlpPolicy", env, buffer_size=500, learning_starts=10, batch_size=8, policy_kwargs={"net_arch": [16]})
model.learn(30)
save_checkpoint(model, folder)
model.learn(20, reset_num_timesteps=False)
full_save = SAC.save

def save_half_then_hang(self, file, *args, **kwargs):
    data = io.BytesIO()
    full_save(self, data, *args, **kwargs)
    file.write(data.getvalue()[: len(data.getvalue()) // 2])
    file.flush()
    print("mid-write", flush=True)
    time.sleep(600)

SAC.save = save_half_then_hang  # on the class: save() pickles the instance's attributes
save_checkpoint(model, folder)
"""


def test_a_save_killed_mid_write_leaves_the_previous_checkpoint_loadable(tmp_path):
    from stable_baselines3 import SAC

    from sb3_core.zoo.checkpoint import latest_checkpoint, load_training_state, prune_checkpoints

    folder = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-c", _KILLED_MID_SAVE, str(folder)], env=environ(), stdout=subprocess.PIPE, text=True
    )
    assert process.stdout.readline().strip() == "mid-write", "the save did not start"
    process.send_signal(signal.SIGKILL)  # half of the 50-step model zip is on disk
    process.wait()
    assert (folder / ".rl_model_50_steps.zip.tmp").is_file() and not (folder / "rl_model_50_steps.zip").exists()
    assert latest_checkpoint(folder) == folder / "rl_model_30_steps.zip"
    model = SAC.load(folder / "rl_model_30_steps.zip", device="cpu")
    state = load_training_state(model, folder / "rl_model_30_steps.zip", verbose=0)
    assert model.num_timesteps == state["num_timesteps"] == 30 and model.replay_buffer.size() == 30
    # The next save's pruning removes what the killed one left: the partial zip, and its buffer and RNG state; and
    # the temporary curve of an evaluation killed mid-write.
    (folder / ".evaluations.tmp.npz").write_bytes(b"PK\x03\x04 cut off")
    prune_checkpoints(folder, keep=1)
    assert sorted(p.name for p in folder.iterdir()) == [
        "rl_model_30_steps.complete",
        "rl_model_30_steps.zip",
        "rl_model_replay_buffer_30_steps.pkl",
        "rl_model_rng_state_30_steps.pkl",
    ]


def test_an_exception_mid_write_keeps_the_checkpoint_it_would_replace(tmp_path):
    from sb3_core.zoo.checkpoint import save_checkpoint
    from sb3_core.zoo.runs import checkpoint_files

    model = _sac_after_20_steps()
    paths = save_checkpoint(model, tmp_path)
    before = {key: path.read_bytes() for key, path in paths.items()}
    model.replay_buffer.rewards[:] = 123.0  # a different buffer at the same step, as a Ctrl-C at a save step writes

    def interrupted(file, *args, **kwargs):
        file.write(b"partial")
        raise KeyboardInterrupt  # Ctrl-C in the middle of writing the buffer

    model.save_replay_buffer = interrupted
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(model, tmp_path)
    assert {key: path.read_bytes() for key, path in checkpoint_files(tmp_path, 20).items()} == before
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("foreign", ["/etc/passwd", "../../outside.pkl", "rl_model_replay_buffer_20_steps.pkl"])
def test_a_manifest_naming_a_file_outside_its_state_makes_the_state_incomplete(foreign, tmp_path, capsys):
    import json

    from sb3_core.zoo.checkpoint import is_complete, latest_checkpoint, manifest_path, save_checkpoint

    (tmp_path / "outside.pkl").write_bytes(b"")  # each name exists, seen from the run folder
    run = tmp_path / "a" / "run"
    model = _sac_after_20_steps()
    save_checkpoint(model, run)
    model.learn(10, reset_num_timesteps=False)
    newest = save_checkpoint(model, run)["model"]
    assert is_complete(newest)
    manifest = manifest_path(newest)
    record = json.loads(manifest.read_text())
    record["files"]["replay_buffer"] = foreign
    manifest.write_text(json.dumps(record))
    # -i falls back to the complete state before it, rather than resuming with an empty buffer and no RNG state.
    assert not is_complete(newest) and latest_checkpoint(run) == run / "rl_model_20_steps.zip"
    warnings = [line for line in capsys.readouterr().out.splitlines() if "WARNING" in line]
    assert len(warnings) == 1 and str(manifest) in warnings[0] and foreign in warnings[0], warnings


@pytest.mark.parametrize("state", ["checkpoint", "final state"])
def test_a_state_whose_write_fails_on_a_full_disk_leaves_none_of_its_files(state, tmp_path):
    import errno

    from sb3_core.zoo.checkpoint import latest_checkpoint, save_checkpoint, save_final_state

    model = _sac_after_20_steps()
    save_checkpoint(model, tmp_path)
    model.learn(10, reset_num_timesteps=False)
    before = sorted(p.name for p in tmp_path.iterdir())

    def disk_fills(file, *args, **kwargs):
        file.write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")  # what write() raises: no file name

    if state == "checkpoint":  # the buffer and RNG state are written, then the zip fills the disk
        model.save = disk_fills
        with pytest.raises(OSError, match="No space left") as failed:
            save_checkpoint(model, tmp_path)
        assert failed.value.filename == str(tmp_path / "rl_model_30_steps.zip")
    else:  # rl_zoo3 wrote the final model; the RNG state is written, then the buffer fills the disk
        model.save(tmp_path / "final.zip")
        before.append("final.zip")
        model.save_replay_buffer = disk_fills
        with pytest.raises(OSError, match="No space left") as failed:
            save_final_state(model, tmp_path, tmp_path / "final.zip")
        assert failed.value.filename == str(tmp_path / "replay_buffer.pkl")
    # Nothing of the state that did not complete takes space; the complete checkpoint before it is intact.
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(before)
    assert latest_checkpoint(tmp_path) == tmp_path / "rl_model_20_steps.zip"


def test_newest_state_is_the_complete_final_state_else_the_newest_complete_checkpoint(tmp_path):
    """The one decision of which saved state a run folder resumes from (train -i RUN and the sweep both use it)."""
    from sb3_core.zoo.checkpoint import is_complete, newest_state, prune_checkpoints, save_checkpoint, save_final_state

    run = tmp_path / "ZooToy-pixel-target-v0_1"
    run.mkdir()
    assert newest_state(run) is None
    model = _sac_after_20_steps()
    final = run / "ZooToy-pixel-target-v0.zip"  # the env name comes from the folder's name
    model.save(final)
    assert newest_state(run) == final and not is_complete(final)  # a final model without its state: still one
    save_checkpoint(model, run)
    model.learn(10, reset_num_timesteps=False)
    save_checkpoint(model, run)
    # The final model is older and stateless: the newest complete checkpoint wins; then an incomplete newer one
    # (its manifest never written) does not.
    assert newest_state(run) == run / "rl_model_30_steps.zip"
    (run / "rl_model_30_steps.complete").unlink()
    assert newest_state(run) == run / "rl_model_20_steps.zip"
    # A finished run: its final state supersedes every checkpoint (whose buffers the pruning takes).
    model.save(final)
    save_final_state(model, run, final)
    prune_checkpoints(run, keep=0)
    assert newest_state(run, "ZooToy/pixel-target-v0") == newest_state(run) == final
