"""SequenceReplayBuffer: windows within one episode and behind the write pointer, flags, memory, persistence."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from sb3_core.buffers import SequenceReplayBuffer

OBS = spaces.Box(0, 255, (3, 4, 4), dtype=np.uint8)
ACT = spaces.Box(-1, 1, (2,), dtype=np.float32)


def frame(episode: int, step: int) -> np.ndarray:
    """Channel 0 carries the episode id, channel 1 the step inside the episode."""
    obs = np.zeros((1, *OBS.shape), dtype=np.uint8)
    obs[0, 0], obs[0, 1] = episode % 256, step
    return obs


def fill(buffer: SequenceReplayBuffer, lengths: list[int], end: str = "truncated", first_episode: int = 0) -> None:
    """Add episodes of the given lengths; ``end`` says how they finish ("truncated", "terminated", "mixed")."""
    for index, length in enumerate(lengths):
        episode = first_episode + index
        for step in range(length):
            last = step == length - 1
            truncated = last and (end == "truncated" or (end == "mixed" and episode % 2 == 0))
            buffer.add(
                frame(episode, step),
                None,
                np.full((1, 2), step / 100, np.float32),
                np.array([float(step)]),
                np.array([last]),
                [{"TimeLimit.truncated": truncated}],
            )


def check_windows(buffer: SequenceReplayBuffer, n: int, length: int) -> None:
    np.random.seed(0)
    batch = buffer.sample_sequences(n, length)
    obs = batch.observations.numpy()
    episodes, steps = obs[:, :, 0, 0, 0], obs[:, :, 1, 0, 0].astype(int)
    assert (episodes == episodes[:, :1]).all(), "a window crosses an episode boundary"
    assert (np.diff(steps, axis=1) == 1).all(), "a window is not consecutive (crossed the write pointer)"
    # Rewards and actions are the ones stored with each frame.
    assert np.allclose(batch.rewards.numpy(), steps)
    assert np.allclose(batch.actions.numpy()[..., 0], steps / 100)


def test_windows_stay_inside_episodes_and_behind_the_write_pointer() -> None:
    buffer = SequenceReplayBuffer(100, OBS, ACT, device="cpu", sequence_length=6)
    fill(buffer, [7, 3, 12, 20], end="mixed")
    assert not buffer.full
    check_windows(buffer, 500, 6)
    # Wrap around several times: the oldest episode is partly overwritten and the seam moves.
    fill(buffer, [9, 31, 5, 17, 40, 11, 26], end="mixed", first_episode=4)
    assert buffer.full
    for length in (2, 6, 10):
        check_windows(buffer, 500, length)


def test_every_valid_start_is_reachable_and_the_seam_is_never_crossed() -> None:
    buffer = SequenceReplayBuffer(30, OBS, ACT, device="cpu", sequence_length=4)
    fill(buffer, [25])
    fill(buffer, [10], first_episode=1)  # rows 25..29 then 0..4: episode 0's first 5 steps are overwritten
    starts = {tuple(s) for s in buffer.valid_starts(4).tolist()}
    # pos = 5: row 4 is the newest step, row 5 (episode 0, step 5) the oldest.
    assert (5, 0) in starts and (1, 0) in starts
    assert (27, 0) in starts  # rows 27, 28, 29, 0 wrap in storage but are consecutive steps of episode 1
    assert (2, 0) not in starts  # rows 2..5 would cross the write pointer
    assert (22, 0) not in starts  # rows 22..25 would join episode 0's end to episode 1's start
    # Episode 0's rows 5..24 give 17 windows; episode 1 at rows 25..29, 0..4 gives 7 (they may wrap in storage).
    assert len(starts) == 17 + 7
    check_windows(buffer, 300, 4)


def test_short_episodes_are_never_sampled_and_errors_are_clear() -> None:
    buffer = SequenceReplayBuffer(50, OBS, ACT, device="cpu", sequence_length=5)
    fill(buffer, [3, 4, 2])
    with pytest.raises(RuntimeError, match="No window of 5"):
        buffer.sample_sequences(2)


def test_truncation_and_termination_flags_and_transition_mask() -> None:
    buffer = SequenceReplayBuffer(100, OBS, ACT, device="cpu", sequence_length=4)
    fill(buffer, [4, 4], end="mixed")  # episode 0 truncated, episode 1 terminated
    assert buffer.truncated[3, 0] and not buffer.terminated[3, 0]
    assert buffer.terminated[7, 0] and not buffer.truncated[7, 0]
    assert buffer.episode_starts[[0, 4], 0].all() and not buffer.episode_starts[[1, 2, 3, 5], 0].any()
    np.random.seed(0)
    batch = buffer.sample_sequences(50, 4)
    episodes = batch.observations[:, 0, 0, 0, 0].numpy()
    mask, terminated = batch.transition_mask.numpy(), batch.terminated.numpy()
    assert (mask[:, :-1] == 1).all()
    # The truncated end is masked (no next frame is stored, and it must not count as terminal) ...
    assert (mask[episodes == 0, -1] == 0).all() and (terminated[episodes == 0] == 0).all()
    assert (batch.truncated.numpy()[episodes == 0, -1] == 1).all()
    # ... while the terminated end is a full transition with a terminal flag.
    assert (mask[episodes == 1, -1] == 1).all() and (terminated[episodes == 1, -1] == 1).all()
    # Without timeout handling every end is a termination.
    plain = SequenceReplayBuffer(100, OBS, ACT, device="cpu", handle_timeout_termination=False)
    fill(plain, [3])
    assert plain.terminated[2, 0] and not plain.truncated.any()


def test_single_transition_sampling_reads_the_next_frame_and_skips_truncated_ends() -> None:
    """SB3's ``sample(batch_size)``: (o_t, a_t, r_t, o_{t+1}) of one episode; a terminated end with done = 1; a
    truncated end (no stored next frame) never; two env columns kept apart."""
    buffer = SequenceReplayBuffer(100, OBS, ACT, device="cpu", sequence_length=3)
    fill(buffer, [4, 4, 3], end="mixed")  # episodes 0 and 2 truncated, 1 terminated
    with pytest.raises(RuntimeError, match="No transition"):
        SequenceReplayBuffer(10, OBS, ACT, device="cpu").sample(4)
    np.random.seed(0)
    batch = buffer.sample(400)
    obs, nxt = batch.observations.numpy(), batch.next_observations.numpy()
    episode, step = obs[:, 0, 0, 0], obs[:, 1, 0, 0].astype(int)
    dones, rewards = batch.dones.numpy()[:, 0], batch.rewards.numpy()[:, 0]
    assert batch.dones.shape == (400, 1) and batch.rewards.shape == (400, 1)
    np.testing.assert_allclose(rewards, step)  # fill() pays the step index
    np.testing.assert_allclose(batch.actions.numpy(), np.repeat(step[:, None] / 100, 2, axis=1), rtol=1e-6)
    terminal = dones == 1
    assert set(zip(episode[terminal], step[terminal])) == {(1, 3)}  # the one terminated end, and it was drawn
    assert (nxt[~terminal, 0, 0, 0] == episode[~terminal]).all()  # the next frame is of the same episode ...
    assert (nxt[~terminal, 1, 0, 0].astype(int) == step[~terminal] + 1).all()  # ... and the next step
    # Truncated ends (episode 0 step 3, episode 2 step 2) have no next frame and are never drawn; all 9 others are.
    assert set(zip(episode.tolist(), step.tolist())) == {
        (0, 0),
        (0, 1),
        (0, 2),
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 3),
        (2, 0),
        (2, 1),
    }

    two = SequenceReplayBuffer(40, OBS, ACT, device="cpu", n_envs=2, sequence_length=2)
    for step in range(6):
        two.add(
            np.concatenate([frame(0, step), frame(1, step)]),
            None,
            np.zeros((2, 2)),
            np.zeros(2),
            np.array([False, False]),
            [{}, {}],
        )
    np.random.seed(1)
    pair = two.sample(200)
    assert (pair.next_observations.numpy()[:, 0] == pair.observations.numpy()[:, 0]).all()  # same env column
    assert set(pair.observations.numpy()[:, 0, 0, 0].tolist()) == {0, 1}


def test_truncate_last_steps_closes_the_running_episode() -> None:
    buffer = SequenceReplayBuffer(100, OBS, ACT, device="cpu", sequence_length=3)
    for step in range(5):  # an episode that is still running
        buffer.add(frame(0, step), None, np.zeros((1, 2)), np.zeros(1), np.array([False]), [{}])
    buffer.truncate_last_steps()
    assert buffer.truncated[4, 0]
    buffer.add(frame(1, 0), None, np.zeros((1, 2)), np.zeros(1), np.array([False]), [{}])
    assert buffer.episode_starts[5, 0]
    assert all(start < 3 for start, _ in buffer.valid_starts(3).tolist())


def test_parallel_envs_are_separate_columns() -> None:
    buffer = SequenceReplayBuffer(40, OBS, ACT, device="cpu", n_envs=2, sequence_length=3)
    for step in range(20):
        obs = np.concatenate([frame(0, step % 7), frame(1, step % 5)])
        done = np.array([step % 7 == 6, step % 5 == 4])
        buffer.add(obs, None, np.zeros((2, 2)), np.full(2, step % 7), done, [{}, {}])
    np.random.seed(1)
    batch = buffer.sample_sequences(200, 3)
    obs = batch.observations.numpy()
    assert (np.diff(obs[:, :, 1, 0, 0].astype(int), axis=1) == 1).all()
    assert set(obs[:, 0, 0, 0, 0].tolist()) == {0, 1}


def test_each_frame_is_stored_once_and_memory_is_within_5_percent() -> None:
    image = spaces.Box(0, 255, (3, 64, 64), dtype=np.uint8)
    buffer = SequenceReplayBuffer(10_000, image, spaces.Box(-1, 1, (6,), dtype=np.float32), device="cpu")
    raw = 10_000 * 3 * 64 * 64
    assert buffer.frame_nbytes == raw
    assert not hasattr(buffer, "next_observations")
    assert buffer.nbytes <= 1.05 * raw
    assert "GiB" in buffer.memory_summary()
    dict_space = spaces.Dict({"image": image, "proprio": spaces.Box(-1, 1, (9,), dtype=np.float32)})
    dict_buffer = SequenceReplayBuffer(1_000, dict_space, ACT, device="cpu")
    assert dict_buffer.frame_nbytes == 1_000 * (3 * 64 * 64 + 9 * 4)
    assert dict_buffer.nbytes <= 1.05 * dict_buffer.frame_nbytes


def test_buffer_pickles_with_its_flags(tmp_path) -> None:
    from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

    buffer = SequenceReplayBuffer(60, OBS, ACT, device="cpu", sequence_length=4)
    fill(buffer, [10, 7], end="mixed")
    save_to_pkl(tmp_path / "buffer.pkl", buffer)
    loaded = load_from_pkl(tmp_path / "buffer.pkl")
    for name in ("observations", "actions", "rewards", "episode_starts", "terminated", "truncated"):
        assert np.array_equal(getattr(loaded, name), getattr(buffer, name))
    assert loaded.pos == buffer.pos and np.array_equal(loaded.valid_starts(), buffer.valid_starts())
    # Writing continues where it stopped: the next episode starts a new one.
    fill(loaded, [5], first_episode=2)
    assert loaded.episode_starts[17, 0]
    check_windows(loaded, 100, 4)


@pytest.mark.parametrize("dict_obs", [False, True])
def test_a_filling_buffer_pickles_only_its_rows_and_loads_at_full_capacity(tmp_path, dict_obs) -> None:
    from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

    image = spaces.Box(0, 255, (3, 32, 32), dtype=np.uint8)
    space = spaces.Dict({"image": image, "proprio": spaces.Box(-1, 1, (2,), np.float32)}) if dict_obs else image
    buffer = SequenceReplayBuffer(2_000, space, ACT, device="cpu", sequence_length=4)
    rng = np.random.default_rng(0)
    for step in range(100):  # 5% of the capacity, in episodes of 20
        frames = rng.integers(0, 256, (1, *image.shape), dtype=np.uint8)
        obs = {"image": frames, "proprio": rng.random((1, 2), dtype=np.float32)} if dict_obs else frames
        done = np.array([step % 20 == 19])
        action = rng.random((1, 2), dtype=np.float32)
        buffer.add(obs, None, action, rng.random(1), done, [{"TimeLimit.truncated": done[0]}])
    save_to_pkl(tmp_path / "buffer.pkl", buffer)
    # The pickle holds the 100 filled rows, not the 2,000 of the capacity (which is 20x larger).
    assert (tmp_path / "buffer.pkl").stat().st_size < 0.1 * buffer.nbytes
    loaded = load_from_pkl(tmp_path / "buffer.pkl")
    assert loaded.nbytes == buffer.nbytes and loaded.buffer_size == 2_000 and loaded.pos == 100
    names = ("observations", "actions", "rewards", "episode_starts", "terminated", "truncated")
    for name in names:
        saved, restored = getattr(buffer, name), getattr(loaded, name)
        for key in saved if isinstance(saved, dict) else [None]:
            a, b = (saved[key], restored[key]) if key else (saved, restored)
            assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b), (name, key)
    np.random.seed(1)
    before = buffer.sample_sequences(8, 4)
    np.random.seed(1)
    after = loaded.sample_sequences(8, 4)
    assert th_equal(before.actions, after.actions) and th_equal(before.rewards, after.rewards)
    # A full buffer (wrapped) pickles whole and still round-trips.
    fill(full := SequenceReplayBuffer(30, OBS, ACT, device="cpu", sequence_length=4), [20, 20])
    save_to_pkl(tmp_path / "full.pkl", full)
    again = load_from_pkl(tmp_path / "full.pkl")
    assert again.full and again.pos == full.pos and np.array_equal(again.observations, full.observations)


def th_equal(a, b) -> bool:
    return bool((a == b).all())
