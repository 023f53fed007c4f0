"""SAC+RAD (sb3_core.rad_sac): the per-batch crop, shapes, the shared detached convolutions, save/load, learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from pixel_toy_envs import CuePixelEnv
from sb3_core.rad_sac import RADSAC, RADEncoder, RandomCropReplayBuffer, random_batch_crop


def make_model(size: int = 28, crop_size: int = 24, **overrides) -> RADSAC:
    env = make_vec_env(lambda: CuePixelEnv(size=size, episode_length=16), n_envs=1, seed=0)
    kwargs = dict(batch_size=32, learning_starts=64, buffer_size=2_000, policy_kwargs=dict(net_arch=[64, 64]), seed=0)
    kwargs.update(overrides)
    return RADSAC("CnnPolicy", env, crop_size=crop_size, device="cpu", **kwargs)


def test_random_batch_crop_takes_one_window_per_image() -> None:
    th.manual_seed(0)
    # Every pixel holds its own (row, column): a crop's top-left pixel tells where its window is.
    rows, cols = th.meshgrid(th.arange(10), th.arange(10), indexing="ij")
    image = (rows * 10 + cols).to(th.uint8)
    images = image.expand(64, 3, 10, 10)
    crops = random_batch_crop(images, 6)
    assert crops.shape == (64, 3, 6, 6)
    corners = crops[:, 0, 0, 0].long()
    tops, lefts = corners // 10, corners % 10
    assert tops.max() <= 4 and lefts.max() <= 4
    assert len(set(zip(tops.tolist(), lefts.tolist()))) > 10  # offsets differ across the batch
    for crop, top, left in zip(crops, tops, lefts):
        assert th.equal(crop, images[0, :, top : top + 6, left : left + 6])
    with pytest.raises(ValueError, match=r"crop_size=11 must be in \[1, 10\] for 10x10 frames"):
        random_batch_crop(images, 11)


def test_the_buffer_crops_every_sample_and_observation_and_next_observation_apart() -> None:
    space = spaces.Box(0, 255, (3, 12, 12), dtype=np.uint8)
    buffer = RandomCropReplayBuffer(100, space, spaces.Box(-1, 1, (1,)), device="cpu", crop_size=8)
    frame = np.arange(3 * 12 * 12, dtype=np.int64).reshape(1, 3, 12, 12) % 251
    for _ in range(20):  # the same frame as observation and next observation of every transition
        buffer.add(frame.astype(np.uint8), frame.astype(np.uint8), np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])
    th.manual_seed(0)
    batch = buffer.sample(32)
    assert batch.observations.shape == batch.next_observations.shape == (32, 3, 8, 8)
    # Fresh windows per sample and per side: the same stored frame gives different crops.
    assert len({tuple(obs.flatten()[:4].tolist()) for obs in batch.observations}) > 5
    assert not th.equal(batch.observations, batch.next_observations)
    with pytest.raises(ValueError, match=r"crop_size=13 must be in \[1, 12\]"):
        RandomCropReplayBuffer(100, space, spaces.Box(-1, 1, (1,)), crop_size=13)


def test_the_encoder_centre_crops_full_frames_and_takes_training_crops_as_they_are() -> None:
    encoder = RADEncoder(spaces.Box(0, 255, (9, 28, 28), dtype=np.uint8), crop_size=24)
    full = th.rand(2, 9, 28, 28)
    features = encoder(full)
    assert features.shape == (2, 50) and features.abs().max() <= 1.0  # tanh output
    assert th.allclose(features, encoder(full[:, :, 2:26, 2:26]))
    with pytest.raises(ValueError, match="crop_size=30 must be in"):
        RADEncoder(spaces.Box(0, 255, (9, 28, 28), dtype=np.uint8), crop_size=30)


def test_the_actor_sees_the_critics_convolutions_detached() -> None:
    model = make_model()
    policy = model.policy
    actor_encoder, critic_encoder = policy.actor.features_extractor, policy.critic.features_extractor
    assert actor_encoder.encoder.convs is critic_encoder.encoder.convs
    assert actor_encoder.encoder.head is not critic_encoder.encoder.head
    conv_ids = {id(p) for p in critic_encoder.encoder.convs.parameters()}
    assert not conv_ids & {id(p) for g in policy.actor.optimizer.param_groups for p in g["params"]}
    assert conv_ids <= {id(p) for g in policy.critic.optimizer.param_groups for p in g["params"]}
    # The actor's loss reaches its own head, never the shared convolutions.
    obs = th.rand(4, 3, 28, 28)
    policy.actor(obs).sum().backward()
    assert all(p.grad is None for p in critic_encoder.encoder.convs.parameters())
    assert any(p.grad is not None for p in actor_encoder.encoder.head.parameters())


@pytest.mark.slow
def test_rad_sac_learns_the_pixel_cue() -> None:
    model = make_model()
    model.learn(480)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10, deterministic=True)
    # A uniform random policy earns 0 in expectation, the best 16; one that ignores the frame earns about 0.
    assert mean_return > 10.0


def test_rad_sac_saves_and_loads_its_crop_and_shared_convolutions(tmp_path) -> None:
    model = make_model()
    model.learn(96)  # past learning_starts (64): some updates made, so the weights are not the initial ones
    env = model.get_env()
    model.save(tmp_path / "rad")
    loaded = RADSAC.load(tmp_path / "rad", env=env, device="cpu")
    assert loaded.crop_size == 24
    assert loaded.policy.actor.features_extractor.encoder.convs is loaded.policy.critic.features_extractor.encoder.convs
    obs = env.reset()
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_rad_sac_files_load_through_the_no_code_loaders(tmp_path) -> None:
    """The evaluate tool's zip loader and the resume's pickle loader accept RADSAC's own files: its crop buffer is
    one of the replay buffer classes they allow (the six-task grid's final evaluations failed on it)."""
    from sb3_core.save_util import safe_custom_objects
    from sb3_core.zoo.safe_files import load_pickle

    model = make_model()
    model.learn(96)
    model.save(tmp_path / "rad")
    model.save_replay_buffer(tmp_path / "replay_buffer")
    zip_path = tmp_path / "rad.zip"
    objects = safe_custom_objects(zip_path, RADSAC)
    assert objects["replay_buffer_class"] is RandomCropReplayBuffer
    env = model.get_env()
    loaded = RADSAC.load(zip_path, env=env, device="cpu", custom_objects=objects)
    obs = env.reset()
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    buffer = load_pickle(tmp_path / "replay_buffer.pkl", "replay_buffer")
    assert isinstance(buffer, RandomCropReplayBuffer) and buffer.crop_size == 24
    assert buffer.pos == model.replay_buffer.pos
    assert np.array_equal(buffer.observations, model.replay_buffer.observations)


def test_bad_policy_and_buffer_are_refused_with_what_is_accepted() -> None:
    env = make_vec_env(lambda: CuePixelEnv(size=28), n_envs=1)
    with pytest.raises(ValueError, match="use 'CnnPolicy'"):
        RADSAC("MlpPolicy", env)
    from stable_baselines3.common.buffers import ReplayBuffer

    with pytest.raises(TypeError, match="must subclass RandomCropReplayBuffer"):
        RADSAC("CnnPolicy", env, replay_buffer_class=ReplayBuffer)
