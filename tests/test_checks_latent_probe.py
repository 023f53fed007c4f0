"""``sb3_core.zoo.checks.latent_probe`` on a real DCS env: the same episodes give the same features, run after run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import distracting_envs  # noqa: F401  (registers DCS/*)
from pixel_toy_envs import TINY_DCS_KWARGS, tiny_dcs_policy_kwargs
from sb3_core import CoReSAC
from sb3_core.zoo.checks import latent_probe

ENV_ID = "DCS/cartpole-swingup-clean-v0"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_collect_repeats_its_episodes_exactly_though_coresac_acts_on_posterior_samples() -> None:
    env = gym.make(ENV_ID, **TINY_DCS_KWARGS)
    model = CoReSAC("CnnPolicy", env, policy_kwargs=tiny_dcs_policy_kwargs(), buffer_size=100, seed=0, device="cpu")
    assert not model.policy.features_extractor.propagate_mean_when_deterministic  # so the filter draws samples
    first, states, names = latent_probe.collect(model, ENV_ID, TINY_DCS_KWARGS, None, range(3))
    again, states_again, _ = latent_probe.collect(model, ENV_ID, TINY_DCS_KWARGS, None, range(3))
    assert first.shape == (75, model.policy.features_extractor.features_dim) and len(names) == states.shape[1] == 5
    np.testing.assert_array_equal(states_again, states)
    np.testing.assert_array_equal(again, first)
    # The features follow the episode: not one vector repeated.
    assert np.abs(first[1:] - first[:-1]).max() > 1e-3
