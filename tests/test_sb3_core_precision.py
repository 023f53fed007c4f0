"""``mixed_precision``: the "auto" choice, fp32 left untouched by it, and bf16 training that follows fp32's losses."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from pixel_toy_envs import CuePixelEnv, tiny_kwargs
from sb3_core import CoReSAC, precision

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _fake_cpu(monkeypatch: pytest.MonkeyPatch, amx: bool, avx512_bf16: bool) -> None:
    monkeypatch.setattr(th.cpu, "_is_amx_tile_supported", lambda: amx)
    monkeypatch.setattr(th.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)


@pytest.mark.parametrize(
    "amx,avx512_bf16,expected",
    [(True, True, "bf16"), (False, True, "bf16"), (True, False, "bf16"), (False, False, "no")],
)
def test_auto_picks_bf16_only_where_the_cpu_has_it_natively(monkeypatch, amx, avx512_bf16, expected) -> None:
    _fake_cpu(monkeypatch, amx, avx512_bf16)
    chosen, reason = precision.resolve_mixed_precision("auto", th.device("cpu"))
    assert chosen == expected and "auto" in reason
    assert ("AMX or AVX-512-BF16" in reason) == (expected == "no")
    for explicit in ("no", "bf16"):  # explicit choices are kept whatever the CPU
        assert precision.resolve_mixed_precision(explicit, th.device("cpu"))[0] == explicit
    with pytest.raises(ValueError, match="mixed_precision must be one of"):
        precision.resolve_mixed_precision("fp16", th.device("cpu"))


def test_auto_is_the_default_and_is_logged_once(monkeypatch, capsys) -> None:
    _fake_cpu(monkeypatch, amx=False, avx512_bf16=False)
    model = CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(verbose=1))
    assert model.mixed_precision == "auto" and model.encoder_precision == "no"
    assert capsys.readouterr().out.count("mixed_precision='auto'") == 1
    _fake_cpu(monkeypatch, amx=True, avx512_bf16=True)
    assert CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs()).encoder_precision == "bf16"


def _train(mixed_precision: str, updates: int = 6) -> dict[str, th.Tensor]:
    model = CoReSAC(
        "CnnPolicy", CuePixelEnv(episode_length=16), **tiny_kwargs(learning_starts=32, mixed_precision=mixed_precision)
    )
    model.learn(32 + 2 * updates)
    return {name: value.detach().clone() for name, value in model.policy.state_dict().items()}


@pytest.mark.parametrize("native", [False, True], ids=["no-native-bf16", "native-bf16"])
def test_auto_trains_bit_identically_to_the_explicit_choice(monkeypatch, native: bool) -> None:
    _fake_cpu(monkeypatch, amx=native, avx512_bf16=native)
    auto, explicit = _train("auto"), _train("bf16" if native else "no")
    assert all(th.equal(auto[key], explicit[key]) for key in auto)


def test_fp32_never_enters_autocast(monkeypatch) -> None:
    _fake_cpu(monkeypatch, amx=True, avx512_bf16=True)
    seen: list[bool] = []
    model = CoReSAC(
        "CnnPolicy", CuePixelEnv(episode_length=16), **tiny_kwargs(learning_starts=16, mixed_precision="no")
    )
    encoder = model.policy.features_extractor.encoder
    original = encoder.forward
    monkeypatch.setattr(
        encoder, "forward", lambda images: (seen.append(th.is_autocast_enabled("cpu")), original(images))[1]
    )
    model.learn(24)
    assert seen and not any(seen)


def _loss_curves(
    mixed_precision: str, frames: np.ndarray, actions: np.ndarray, rewards: np.ndarray, updates: int, seed: int = 0
) -> dict[str, np.ndarray]:
    """Per-update losses of a small CoReSAC trained on a fixed buffer of DCS frames."""
    from gymnasium import spaces
    from stable_baselines3.common.logger import configure

    kwargs = tiny_kwargs(
        mixed_precision=mixed_precision, batch_size=8, sequence_length=16, buffer_size=len(frames), seed=seed
    )
    kwargs["policy_kwargs"]["features_extractor_kwargs"].update(crop_size=56, feature_dim=50, cnn_channels=16)
    env = CuePixelEnv(size=64)
    env.observation_space = spaces.Box(0, 255, frames.shape[1:], np.uint8)
    model = CoReSAC("CnnPolicy", env, **kwargs)
    model.set_logger(configure(None, []))
    for t, frame in enumerate(frames):
        last = (t + 1) % 125 == 0
        model.replay_buffer.add(
            frame.transpose(2, 0, 1)[None],
            None,
            actions[t][None],
            rewards[t][None],
            np.array([last]),
            [{"TimeLimit.truncated": last}],
        )
    model.gradient_steps = 1
    curves: dict[str, list[float]] = {}
    for _ in range(updates):
        for key, value in model._gradient_update(8).items():
            curves.setdefault(key, []).append(value)
        model._n_updates += 1
    return {key: np.asarray(values) for key, values in curves.items()}


@pytest.mark.slow
def test_bf16_losses_follow_fp32_on_dcs_frames() -> None:
    """On one buffer of DCS frames, 300 updates with a bf16 encoder give loss curves as close to fp32's (same seed)
    as two fp32 runs with different seeds are to each other: over the last 100 updates, each term's mean differs
    from fp32's by at most 10 % or twice the fp32 seed-to-seed difference, whichever is larger."""
    import gymnasium as gym

    import distracting_envs  # noqa: F401

    env = gym.make("DCS/cartpole-swingup-dynamic-medium-v0", height=64, width=64, render_quality="fast")
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    frames, actions, rewards = [], [], []
    for _ in range(500):  # four episodes of 125 agent steps
        action = env.action_space.sample()
        frames.append(obs)
        actions.append(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    data = (np.asarray(frames), np.asarray(actions, np.float32), np.asarray(rewards, np.float32))
    curves = {}
    for name, mixed_precision, seed in (("fp32", "no", 0), ("fp32 seed 1", "no", 1), ("bf16", "bf16", 0)):
        losses = _loss_curves(mixed_precision, *data, updates=300, seed=seed)
        curves[name] = {key: value[-100:].mean() for key, value in losses.items()}
    for key in ("contrastive_loss", "kl_loss", "reward_loss", "inverse_dynamics_loss", "critic_loss"):
        fp32, other_seed, bf16 = (curves[name][key] for name in ("fp32", "fp32 seed 1", "bf16"))
        tolerance = max(0.1 * abs(fp32), 2 * abs(other_seed - fp32))
        print(
            f"{key}: fp32 {fp32:.4f}, fp32 other seed {other_seed:.4f}, bf16 {bf16:.4f} "
            f"({100 * (bf16 - fp32) / abs(fp32):+.1f} %, tolerance {tolerance:.4f})"
        )
        assert abs(bf16 - fp32) <= tolerance, key
