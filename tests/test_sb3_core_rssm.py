"""The RSSM's batched sequence filter computes exactly what a step-by-step filter computes, noise included."""

from __future__ import annotations

import pytest
import torch as th

from sb3_core.rssm import RSSM


def _step_by_step(rssm: RSSM, embeds: th.Tensor, actions: th.Tensor) -> list[tuple]:
    """The filter written out one step at a time, drawing each sample when it is needed (the authors' order)."""
    batch = embeds.shape[1]
    prior = rssm.initial_prior(batch, embeds.device, embeds.dtype)
    deter = th.zeros(batch, rssm.deterministic_dim, dtype=embeds.dtype)
    steps = []
    for t in range(embeds.shape[0]):
        if t > 0:
            previous_posterior = steps[-1][2]
            deter, prior = rssm.transition(deter, previous_posterior.sample, actions[t - 1])
        posterior = rssm.correct(deter, embeds[t])
        steps.append((deter, prior, posterior))
    return steps


@pytest.mark.parametrize("batch,stochastic_dim", [(5, 8), (32, 64), (3, 1)])
def test_batched_priors_and_predrawn_noise_match_the_step_by_step_filter(batch: int, stochastic_dim: int) -> None:
    th.manual_seed(0)
    rssm = RSSM(10, 3, 16, stochastic_dim, [20, 20], [20, 20], [20, 20], [20]).double()
    embeds = th.randn(6, batch, 20, dtype=th.float64)
    actions = th.randn(6, batch, 3, dtype=th.float64)
    th.manual_seed(3)
    seq = rssm.observe(embeds, actions)
    after_batched = th.rand(1)
    th.manual_seed(3)
    expected = _step_by_step(rssm, embeds, actions)
    assert th.equal(after_batched, th.rand(1))  # the same number of random draws
    for t, (deter, prior, posterior) in enumerate(expected):
        assert th.allclose(seq.deter[t], deter, rtol=0, atol=1e-13)
        for got, want in [*zip(seq.prior, prior), *zip(seq.posterior, posterior)]:
            assert th.allclose(got[t], want, rtol=0, atol=1e-13), t
    # Without priors (the critic's pass) the posterior path and the random stream are unchanged.
    th.manual_seed(3)
    no_prior = rssm.observe(embeds, actions, with_prior=False)
    assert no_prior.prior is None and th.equal(no_prior.posterior.sample, seq.posterior.sample)
    assert th.equal(after_batched, th.rand(1))


def test_the_sizes_a_module_passes_on_have_the_same_default_in_both_signatures() -> None:
    # CoReFeaturesExtractor passes its sizes to the RSSM and its strides to PixelEncoder, as RADEncoder does; each
    # class states its defaults (so each is usable, and readable, alone) and they must agree.
    import inspect

    from sb3_core.extractor import CoReFeaturesExtractor, PixelEncoder
    from sb3_core.rad_sac import RADEncoder

    def defaults(cls: type) -> dict:
        return {k: p.default for k, p in inspect.signature(cls).parameters.items() if p.default is not p.empty}

    extractor, rssm, pixels, rad = (defaults(c) for c in (CoReFeaturesExtractor, RSSM, PixelEncoder, RADEncoder))
    shared = set(extractor) & set(rssm)
    assert {"obs_mlp_sizes", "prior_sizes", "deterministic_dim", "gaussian_head"} <= shared
    assert {key: extractor[key] for key in shared} == {key: rssm[key] for key in shared}
    assert extractor["cnn_strides"] == pixels["strides"] == rad["strides"] == (2, 1, 1, 1)
    assert extractor["cnn_channels"] == pixels["channels"] == rad["channels"]
