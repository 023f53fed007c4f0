"""``benchmarks/latent_probe.py`` on a real DCS env: the same episodes give the same features, run after run."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from pixel_toy_envs import TINY_EXTRACTOR, TINY_POLICY

import distracting_envs  # noqa: F401  (registers DCS/*)
from sb3_core import CoReSAC

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import latent_probe  # noqa: E402  (benchmarks/ is a folder of scripts, not a package)

ENV_ID = "DCS/cartpole-swingup-clean-v0"
# 64x64 renders, 25 agent steps per episode (200 physics steps at action repeat 8).
ENV_KWARGS = dict(height=64, width=64, render_height=64, render_width=64, render_quality="fast", episode_length=200)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_collect_repeats_its_episodes_exactly_though_coresac_acts_on_posterior_samples() -> None:
    policy_kwargs = dict(TINY_POLICY, features_extractor_kwargs=dict(TINY_EXTRACTOR, crop_size=56))
    model = CoReSAC("CnnPolicy", gym.make(ENV_ID, **ENV_KWARGS), policy_kwargs=policy_kwargs, buffer_size=100,
                    seed=0, device="cpu")  # fmt: skip
    assert not model.policy.features_extractor.propagate_mean_when_deterministic  # so the filter draws samples
    first, states, names = latent_probe.collect(model, ENV_ID, ENV_KWARGS, None, range(3))
    again, states_again, _ = latent_probe.collect(model, ENV_ID, ENV_KWARGS, None, range(3))
    assert first.shape == (75, model.policy.features_extractor.features_dim) and len(names) == states.shape[1] == 5
    np.testing.assert_array_equal(states_again, states)
    np.testing.assert_array_equal(again, first)
    # The features follow the episode: not one vector repeated.
    assert np.abs(first[1:] - first[:-1]).max() > 1e-3
