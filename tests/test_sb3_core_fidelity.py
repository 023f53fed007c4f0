"""CoReSAC's defaults against the authors' update (apple/ml-core), one direct property per difference.

The KL, reward and inverse-dynamics forms are pinned in ``test_sb3_core_losses.py``; here are the RSSM's first
step, the actor's distribution, the actor/alpha rows, the alpha step, the sequential critic step, deterministic
evaluation, the proprioceptive encoder, distinct-episode sampling and episodic training with several envs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger
from torch.distributions import Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

from pixel_toy_envs import CueDictEnv, CuePixelEnv, tiny_kwargs
from sb3_core import PAPER_EQUATIONS, CoReSAC, SequenceReplayBuffer, update
from sb3_core.policies import CoReActor
from sb3_core.rssm import RSSM

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_model(env=None, **overrides) -> CoReSAC:
    return CoReSAC("CnnPolicy", env or CuePixelEnv(episode_length=16), **tiny_kwargs(**overrides))


# ---------------------------------------------------------------------------------------------- 2: first step
def test_first_step_takes_no_gru_step_and_sends_no_gradient_into_the_gru() -> None:
    th.manual_seed(0)
    rssm = RSSM(
        obs_feature_dim=6,
        action_dim=2,
        deterministic_dim=8,
        stochastic_dim=4,
        obs_mlp_sizes=[16, 16],
        gru_mlp_sizes=[16, 16],
        prior_sizes=[16],
        posterior_sizes=[16],
    )
    embeds, actions = th.randn(3, 5, 16), th.randn(3, 5, 2)
    seq = rssm.observe(embeds, actions)
    assert th.equal(seq.deter[0], th.zeros(5, 8))
    assert th.equal(seq.prior.mean[0], th.zeros(5, 4)) and th.equal(seq.prior.log_std[0], th.zeros(5, 4))
    assert not th.equal(seq.deter[1], th.zeros(5, 8))  # later steps do advance the GRU
    # A loss on step 0 alone reaches the posterior, never the GRU or its input MLP.
    seq.posterior.mean[0].sum().backward()
    gru_grads = [p.grad for p in [*rssm.gru.parameters(), *rssm.gru_mlp.parameters()]]
    assert all(grad is None or not grad.any() for grad in gru_grads)
    assert any(p.grad is not None and p.grad.any() for p in rssm.posterior.parameters())


def test_acting_uses_the_same_first_step_rule() -> None:
    model = make_model()
    extractor = model.policy.features_extractor
    obs, _ = CuePixelEnv().reset(seed=0)
    obs_tensor = th.as_tensor(obs).permute(2, 0, 1)[None]
    nonzero_state = (th.ones(1, 16), th.ones(1, 8), th.ones(1, 1))
    with th.no_grad():
        latent, (deter, _) = extractor.filter_step(obs_tensor, nonzero_state, th.ones(1))
        _, (carried, _) = extractor.filter_step(obs_tensor, nonzero_state, th.zeros(1))
    assert th.equal(deter, th.zeros(1, 16)) and not th.equal(carried, th.zeros(1, 16))
    assert th.equal(latent[:, 8:], th.zeros(1, 16))  # the latent is [posterior mean, h] with h = 0


# ---------------------------------------------------------------------------------------------- 5: actor
def test_actor_distribution_is_the_authors_bounded_tanh_gaussian() -> None:
    th.manual_seed(1)
    actor = CoReActor(latent_dim=6, action_dim=3, net_arch=[16]).double()
    with th.no_grad():
        actor.net[-1].bias[:3] = th.tensor([40.0, -40.0, 0.3], dtype=th.float64)  # two means far out
    latent = th.randn(64, 6, dtype=th.float64)
    mean, log_std = actor.params(latent)
    raw_mean = actor.net(latent)[:, :3]
    assert th.allclose(mean, 5.0 * th.tanh(raw_mean / 5.0)) and mean.abs().max() < 5.0
    actions, log_prob = actor.action_log_prob(latent)
    assert actions.abs().max() <= 1.0 - 1e-7  # clamped away from +-1
    # The exact log-density of the clamped action under tanh(N(mean, std)), from torch's own transform.
    reference = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()]).log_prob(actions).sum(-1)
    inside = actions.abs().max(dim=-1).values < 1.0 - 1e-6  # where torch's atanh clamp does not bite
    assert inside.sum() > 10
    assert th.allclose(log_prob[inside], reference[inside], rtol=1e-9, atol=1e-9)
    assert th.equal(actor(latent, deterministic=True), th.tanh(mean))
    sb3 = CoReActor(latent_dim=6, action_dim=3, net_arch=[16], distribution="sb3").double()
    sb3.load_state_dict(actor.state_dict())
    assert th.allclose(sb3.params(latent)[0], raw_mean)  # SB3's form keeps the unbounded mean


def test_actor_and_entropy_losses_average_over_the_window_transitions(monkeypatch: pytest.MonkeyPatch) -> None:
    model = make_model(learning_starts=16)
    model.learn(32)
    rows: list[int] = []
    original = model.actor.action_log_prob
    monkeypatch.setattr(model.actor, "action_log_prob", lambda latent: (rows.append(len(latent)), original(latent))[1])
    model.gradient_steps = 1
    model.train(gradient_steps=1, batch_size=4)
    # One call for the critic target, one for the actor phase (whose log-probs also drive alpha): (T-1) x N rows.
    assert rows == [(8 - 1) * 4, (8 - 1) * 4]


# ---------------------------------------------------------------------------------------------- 6: alpha
def test_entropy_coefficient_step_is_the_authors() -> None:
    model = make_model()
    assert model.log_ent_coef.item() == pytest.approx(-2.3, abs=1e-7)
    lr, target = model.ent_coef_learning_rate, model.target_entropy
    log_alpha = float(model.log_ent_coef.item())
    moment, second = 0.0, 0.0
    for step, mean_log_prob in enumerate([3.0, -0.5], start=1):
        update.entropy_coefficient_step(model._entropy_coefficient(), th.full((10,), mean_log_prob))
        # By hand: d/dlog(alpha) of -alpha (H + mean log pi), clipped to norm 1, then Adam with betas (0.5, 0.999).
        grad = -math.exp(log_alpha) * (target + mean_log_prob)
        grad *= min(1.0, 1.0 / (abs(grad) + 1e-6))
        moment = 0.5 * moment + 0.5 * grad
        second = 0.999 * second + 0.001 * grad**2
        m_hat, v_hat = moment / (1 - 0.5**step), second / (1 - 0.999**step)
        log_alpha -= lr * m_hat / (math.sqrt(v_hat) + 1e-8)
        assert model.log_ent_coef.item() == pytest.approx(log_alpha, abs=1e-6)
    with th.no_grad():
        model.log_ent_coef.fill_(2.9995)
    for _ in range(5):  # each step raises log alpha by about lr = 1e-3: capped at 3
        update.entropy_coefficient_step(model._entropy_coefficient(), th.full((10,), 50.0))
    assert model.log_ent_coef.item() == 3.0
    sb3 = make_model(ent_coef="auto_0.1", ent_coef_update="sb3")
    assert sb3.log_ent_coef.item() == pytest.approx(math.log(0.1))


# ---------------------------------------------------------------------------------------------- 7: critic
@pytest.mark.parametrize("scheme", ["sequential", "joint"])
def test_sequential_update_runs_the_encoder_twice_and_steps_theta_with_the_critic_adam(
    scheme: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = make_model(learning_starts=16, critic_model_update=scheme)
    model.learn(32)
    encoder = model.policy.features_extractor.encoder
    passes: list[int] = []
    monkeypatch.setattr(encoder, "forward", lambda images, f=encoder.forward: (passes.append(1), f(images))[1])
    model.gradient_steps = 1
    model.train(gradient_steps=1, batch_size=4)
    assert len(passes) == (2 if scheme == "sequential" else 1)
    critic_opt = model.policy.critic_optimizer
    extractor_params = {id(p) for p in model.policy.features_extractor.parameters()}
    held = [group for group in critic_opt.param_groups if any(id(p) in extractor_params for p in group["params"])]
    if scheme == "sequential":
        # Theta's critic step: own Adam moments, at the model's lr, as the authors' optimizer_critic.
        assert len(held) == 1 and held[0]["lr"] == model.learning_rate != model.critic_learning_rate
        conv = encoder.convs[0].weight
        assert "exp_avg" in critic_opt.state[conv] and "exp_avg" in model.policy.model_optimizer.state[conv]
        assert not th.equal(critic_opt.state[conv]["exp_avg"], model.policy.model_optimizer.state[conv]["exp_avg"])
    else:
        assert not held


def test_feature_std_is_the_world_model_pass_spread_in_both_schemes() -> None:
    # The same weights, buffer and torch seed: the world-model pass is the same in both schemes (the sequential
    # one's second pass, after the model step, is not), so the health figure of the encoder is the same number.
    figures = {}
    for scheme in ("sequential", "joint"):
        model = make_model(learning_starts=100, critic_model_update=scheme)
        model.learn(32)  # fills the buffer, no update yet
        th.manual_seed(1)
        figures[scheme] = model._gradient_update(4)["feature_std"]
    assert figures["sequential"] == figures["joint"] > 0


def test_the_authors_optimizer_construction_steps_theta_at_the_model_lr_in_the_critic_adam() -> None:
    """The authors' order (train.py): model Adam over the group dicts, then the critic Adam over the critic's
    parameters plus *the same dicts*. torch writes the first optimizer's defaults into those dicts, so the critic
    Adam inherits lr 3e-4 for Theta and 2e-3 for the inverse temperature instead of its own 1e-3."""
    encoder, rssm, q_heads = th.nn.Linear(4, 4), th.nn.GRUCell(4, 4), th.nn.Linear(4, 1)
    inverse_temperature = th.nn.Parameter(th.ones(()))
    model_groups = [
        {"params": encoder.parameters()},
        {"params": rssm.parameters()},
        {"params": [inverse_temperature], "lr": 2e-3},
    ]
    model_adam = th.optim.Adam(model_groups, lr=3e-4)
    critic_groups = [{"params": q_heads.parameters()}]
    critic_groups.extend(model_groups)
    critic_adam = th.optim.Adam(critic_groups, lr=1e-3)
    assert [g["lr"] for g in model_adam.param_groups] == [3e-4, 3e-4, 2e-3]
    assert [g["lr"] for g in critic_adam.param_groups] == [1e-3, 3e-4, 3e-4, 2e-3]


@pytest.mark.parametrize("learning_rate", [3e-4, 1e-4])
def test_the_critic_step_on_theta_takes_the_model_lr_and_follows_its_schedule(learning_rate: float) -> None:
    model = make_model(learning_rate=lambda progress: learning_rate * progress)

    def theta_group_lrs(optimizer: th.optim.Optimizer) -> list[float]:
        theta = {id(p) for p in model.policy.features_extractor.parameters()}  # the model bound at call time
        return [g["lr"] for g in optimizer.param_groups if any(id(p) in theta for p in g["params"])]

    critic_opt, model_opt = model.policy.critic_optimizer, model.policy.model_optimizer
    assert theta_group_lrs(critic_opt) == [pytest.approx(learning_rate)] == theta_group_lrs(model_opt)
    model.set_logger(Logger(folder=None, output_formats=[]))
    model._current_progress_remaining = 0.25
    model._update_learning_rate(model.policy.optimizers())
    assert theta_group_lrs(critic_opt) == [pytest.approx(0.25 * learning_rate)] == theta_group_lrs(model_opt)
    # The heads keep their own lr (scaled by the same schedule), and the old variant stays one argument away.
    assert critic_opt.param_groups[0]["lr"] == pytest.approx(0.25 * model.critic_learning_rate)
    model = make_model(critic_model_learning_rate=1e-3)
    assert theta_group_lrs(model.policy.critic_optimizer) == [1e-3]


# ---------------------------------------------------------------------------------------------- 8: evaluation
def test_deterministic_evaluation_keeps_propagating_posterior_samples() -> None:
    model = make_model()
    obs, _ = CuePixelEnv().reset(seed=2)
    _, state = model.predict(obs, deterministic=True)
    th.manual_seed(0)
    action_a, (_, stoch_a, _) = model.predict(obs, state=state, deterministic=True)
    th.manual_seed(1)
    action_b, (_, stoch_b, _) = model.predict(obs, state=state, deterministic=True)
    assert np.array_equal(action_a, action_b)  # the action is tanh(mean): deterministic
    assert not np.allclose(stoch_a, stoch_b)  # the state carried on is a posterior sample
    model.policy.features_extractor.propagate_mean_when_deterministic = True
    th.manual_seed(0)
    _, (_, mean_a, _) = model.predict(obs, state=state, deterministic=True)
    th.manual_seed(1)
    _, (_, mean_b, _) = model.predict(obs, state=state, deterministic=True)
    assert np.array_equal(mean_a, mean_b)


# ---------------------------------------------------------------------------------------------- 9: proprio
def test_proprioception_is_encoded_into_the_contrastive_target() -> None:
    model = CoReSAC("MultiInputPolicy", CueDictEnv(episode_length=16), **tiny_kwargs(learning_starts=16))
    extractor = model.policy.features_extractor
    layers = list(extractor.vector_encoder)
    assert [m.out_features for m in layers if isinstance(m, th.nn.Linear)] == [200, 200, 200]
    assert [type(m).__name__ for m in layers].count("ELU") == 3 and isinstance(layers[-1], th.nn.ELU)
    model.learn(32)
    batch = model.replay_buffer.sample_sequences(4, 8)
    from sb3_core.augmentation import random_sequence_crop

    crops = random_sequence_crop(extractor.images(batch.observations), extractor.crop_size)
    autocast = update.encoder_autocast(model.encoder_precision, model.device)
    features, actions, seq = update.encode_sequences(extractor, batch, update.pixels(crops), autocast)
    assert features.shape[-1] == 16 + 200
    terms = model._world_model_objective().terms(
        model.policy, features, actions, batch.rewards.transpose(0, 1), crops, seq
    )
    extractor.zero_grad(set_to_none=True)
    terms["contrastive_loss"].backward()
    assert all(p.grad is not None and p.grad.any() for p in extractor.vector_encoder.parameters() if p.dim() > 1)
    raw = CoReSAC(
        "MultiInputPolicy",
        CueDictEnv(),
        **tiny_kwargs(
            policy_kwargs=dict(
                net_arch=[32], features_extractor_kwargs=dict(crop_size=20, feature_dim=16, vector_encoder_sizes=[])
            )
        ),
    )
    assert raw.policy.features_extractor.vector_encoder is None
    assert raw.policy.features_extractor.feature_dim == 16  # raw vectors feed ObsMLP only, as before


# ---------------------------------------------------------------------------------------------- 10: sampling
def _buffer_of_episodes(n_episodes: int, length: int, distinct: bool) -> SequenceReplayBuffer:
    env = CuePixelEnv(episode_length=length)
    buffer = SequenceReplayBuffer(
        n_episodes * length,
        env.observation_space,
        env.action_space,
        "cpu",
        sequence_length=8,
        distinct_episodes=distinct,
    )
    obs = np.zeros((1, *env.observation_space.shape), dtype=np.uint8)
    for episode in range(n_episodes):
        for t in range(length):
            last = t == length - 1
            # Each frame is stamped with its episode, to read back which episode a window came from.
            obs[0, 0, 0, 0] = episode
            info = {"TimeLimit.truncated": last}
            buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.array([last]), [info])
    return buffer


def test_batches_come_from_distinct_episodes_once_enough_are_stored() -> None:
    np.random.seed(0)
    distinct = _buffer_of_episodes(40, 20, distinct=True)
    for _ in range(20):
        episodes = distinct.sample_sequences(32).observations[:, :, 0, 0, 0]
        assert (episodes == episodes[:, :1]).all()  # a window stays in its episode
        assert len(set(episodes[:, 0].tolist())) == 32
    few = _buffer_of_episodes(5, 20, distinct=True)
    assert set(few.sample_sequences(32).observations[:, 0, 0, 0, 0].tolist()) == set(range(5))
    uniform = _buffer_of_episodes(40, 20, distinct=False)
    duplicated = [len(set(uniform.sample_sequences(32).observations[:, 0, 0, 0, 0].tolist())) < 32 for _ in range(20)]
    assert sum(duplicated) > 10  # uniform windows share episodes in most batches


# ---------------------------------------------------------------------------------------------- vec envs
def test_vectorised_envs_train_with_the_default_episodic_train_freq(monkeypatch: pytest.MonkeyPatch) -> None:
    env = make_vec_env(lambda: CuePixelEnv(episode_length=16), n_envs=2, seed=0)
    model = CoReSAC("CnnPolicy", env, **tiny_kwargs(learning_starts=32))
    assert model.train_freq.unit.value == "episode"
    phases: list[int] = []
    original = model.train
    monkeypatch.setattr(
        model,
        "train",
        lambda gradient_steps, batch_size: (phases.append(gradient_steps), original(gradient_steps, batch_size)),
    )
    model.learn(96)
    # One episode per env per phase: 2 x 16 steps collected, then 0.5 updates per step.
    assert phases == [32, 32] and model.num_timesteps == 96 and model._n_updates == 32


def test_paper_equations_preset_trains() -> None:
    model = make_model(learning_starts=16, **PAPER_EQUATIONS)
    assert (model.kl_balance, model.free_nats, model.reward_loss) == (None, 0.0, "mse")
    model.learn(32)
    assert model._n_updates == 8
