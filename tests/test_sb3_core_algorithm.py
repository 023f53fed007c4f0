"""CoReSAC's SB3 integration on a synthetic pixel env: rollout latent, predict, save/load, resume, options."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecTransposeImage

from pixel_toy_envs import CueDictEnv, CuePixelEnv, tiny_kwargs
from sb3_core import CoReSAC, CoReSACPolicy, SequenceReplayBuffer
from sb3_core.augmentation import center_crop
from sb3_core.extractor import CoReFeaturesExtractor

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_model(env=None, **overrides) -> CoReSAC:
    return CoReSAC("CnnPolicy", env or CuePixelEnv(episode_length=16), **tiny_kwargs(**overrides))


def parameters(model: CoReSAC) -> dict[str, th.Tensor]:
    return {name: value.detach().clone() for name, value in model.policy.state_dict().items()}


def same_parameters(a: dict[str, th.Tensor], b: dict[str, th.Tensor]) -> bool:
    return a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a)


class LoggedKeys(KVWriter):
    """A logger output format that remembers every key written."""

    def __init__(self) -> None:
        self.keys: set[str] = set()
        self.values: dict[str, list[float]] = {}

    def write(self, key_values, key_excluded, step=0) -> None:
        for key, value in key_values.items():
            self.keys.add(key)
            if isinstance(value, (int, float)):
                self.values.setdefault(key, []).append(float(value))

    def close(self) -> None:
        pass


def test_defaults_are_the_authors_configuration() -> None:
    model = CoReSAC("CnnPolicy", CuePixelEnv(size=100), device="cpu")
    policy = model.policy
    extractor = policy.features_extractor
    assert isinstance(extractor, CoReFeaturesExtractor) and extractor.features_dim == 64 + 200
    assert (model.buffer_size, model.learning_starts, model.batch_size, model.sequence_length) == (
        100_000,
        1000,
        32,
        32,
    )
    assert (model.kl_coef, model.reward_coef, model.inverse_dynamics_coef, model.tau) == (0.01, 1.0, 1.0, 0.005)
    assert model.update_ratio == 0.5 and model.train_freq.frequency == 1 and model.train_freq.unit.value == "episode"
    lrs = [group["lr"] for opt in policy.optimizers() for group in opt.param_groups]
    # Theta, inverse temperature | Q heads, Theta's critic step (the authors' critic Adam, at the model lr) | actor.
    assert lrs == [3e-4, 2e-3, 1e-3, 3e-4, 1e-3]
    assert (model.free_nats, model.kl_balance, model.reward_loss, model.inverse_dynamics_loss) == (
        1.0,
        0.5,
        "huber",
        "half_squared",
    )
    assert (model.critic_model_update, model.ent_coef_update, model.mixed_precision) == (
        "sequential",
        "authors",
        "auto",
    )
    assert model.log_ent_coef.item() == np.float32(-2.3) and model.ent_coef_optimizer.defaults["betas"] == (0.5, 0.999)
    assert policy.actor.distribution_kind == "authors" and model.replay_buffer.distinct_episodes
    assert not extractor.propagate_mean_when_deterministic
    assert model.target_entropy == -1.0
    convs = [m for m in extractor.encoder.convs if isinstance(m, th.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size, c.stride) for c in convs] == [(32, (3, 3), (2, 2))] + [
        (32, (3, 3), (1, 1))
    ] * 3
    assert extractor.encoder.head[0].out_features == 50
    widths = [m.out_features for m in policy.actor.net if isinstance(m, th.nn.Linear)]
    assert widths == [1024, 1024, 1024, 2]
    assert len(policy.critic.q_networks) == 2
    assert policy.inverse_temperature.item() == pytest.approx(np.log1p(np.e))
    assert isinstance(model.replay_buffer, SequenceReplayBuffer)


def test_learn_logs_every_loss_and_keeps_the_update_ratio() -> None:
    model = make_model(learning_starts=32)
    output = LoggedKeys()
    model.set_logger(Logger(None, [output]))
    model.learn(96, log_interval=1)
    expected = {
        "train/contrastive_loss",
        "train/kl_loss",
        "train/reward_loss",
        "train/inverse_dynamics_loss",
        "train/critic_loss",
        "train/actor_loss",
        "train/ent_coef",
        "train/ent_coef_loss",
        "train/inverse_temperature",
        "train/model_loss",
        "train/n_updates",
        "train/learning_rate",
        "rollout/ep_rew_mean",
    }
    assert expected <= output.keys
    # Training starts after the episode that crosses learning_starts; 0.5 updates per step collected since.
    assert model._n_updates == 0.5 * (96 - 32)
    assert all(np.isfinite(v).all() for v in output.values.values())


def test_fractional_update_ratio_carries_over() -> None:
    model = make_model(learning_starts=32, update_ratio=0.3)
    model.learn(96)
    assert model._n_updates == int(0.3 * (96 - 32))  # 4.8 per 16-step episode: the fractions add up
    model.gradient_steps = 3  # an explicit count is used as given
    model.train(gradient_steps=3, batch_size=4)
    assert model._n_updates == 19 + 3


def test_rollout_latent_resets_at_episode_starts_also_during_warm_up(monkeypatch: pytest.MonkeyPatch) -> None:
    model = make_model(learning_starts=1_000)  # the whole run is random warm-up
    calls: list[tuple[np.ndarray, float]] = []
    original = model.policy.features_extractor.filter_step

    def spy(observations, state, episode_start, deterministic=False):
        calls.append((episode_start.numpy().copy(), float(sum(part.abs().sum() for part in state))))
        # Whatever state is passed where an episode starts, the result is the zero-state one.
        if episode_start.all():
            seed = int(th.randint(0, 2**31, (1,)))
            with th.random.fork_rng():
                th.manual_seed(seed)
                got = original(observations, tuple(part + 3.0 for part in state), episode_start)
            with th.random.fork_rng():
                th.manual_seed(seed)
                zero = original(observations, tuple(th.zeros_like(part) for part in state), episode_start)
            assert th.equal(got[0], zero[0])
        return original(observations, state, episode_start, deterministic)

    monkeypatch.setattr(model.policy.features_extractor, "filter_step", spy)
    model.learn(40)
    starts = [bool(flags[0]) for flags, _ in calls]
    assert [i for i, s in enumerate(starts) if s] == [0, 16, 32]  # episodes of 16 steps
    assert all(norm > 0 for (flags, norm) in calls[1:] if not flags[0])  # the latent is carried inside episodes
    assert calls[16][1] > 0  # the state handed over at an episode start is non-zero, and is masked


def _manual_filter(model: CoReSAC, frames: list[np.ndarray], restart: int, propagate_mean: bool) -> list[np.ndarray]:
    """The filter written out: the first step (and the restart) takes no GRU step, deterministic tanh actions."""
    policy, extractor = model.policy, model.policy.features_extractor
    actions = []
    with th.no_grad():
        deter, stoch = extractor.rssm.initial_state(1, policy.device)
        prev = th.zeros(1, 1)
        for t, frame in enumerate(frames):
            image = center_crop(th.as_tensor(frame).permute(2, 0, 1)[None], extractor.crop_size)
            embed = extractor.encode(image).embed
            if t in (0, restart):
                deter = th.zeros_like(deter)
            else:
                deter, _ = extractor.rssm.transition(deter, stoch, prev, sample=False)
            posterior = extractor.rssm.correct(deter, embed, sample=not propagate_mean)
            stoch = posterior.sample
            mean, _ = policy.actor.params(th.cat([posterior.mean, deter], -1))
            prev = th.tanh(mean)
            actions.append(prev.numpy()[0])
    return actions


@pytest.mark.parametrize("propagate_mean", [False, True], ids=["samples", "mean"])
def test_predict_is_pure_and_matches_a_manual_filter(propagate_mean: bool) -> None:
    model = make_model()
    model.learn(48)  # some training so the weights are not at initialisation
    model.policy.features_extractor.propagate_mean_when_deterministic = propagate_mean
    training_latent = tuple(part.clone() for part in model._last_latent)
    env = CuePixelEnv(episode_length=16)
    obs, _ = env.reset(seed=3)
    frames = [obs]
    for _ in range(5):
        frames.append(env.step(env.action_space.sample())[0])
    th.manual_seed(11)
    state, actions = None, []
    for t, frame in enumerate(frames):
        action, state = model.predict(frame, state=state, episode_start=np.array([t == 3]), deterministic=True)
        actions.append(action)
    th.manual_seed(11)  # the same posterior noise, drawn in the same order
    expected = _manual_filter(model, frames, restart=3, propagate_mean=propagate_mean)
    for t, (got, want) in enumerate(zip(actions, expected)):
        assert np.allclose(got, want, atol=1e-5), t
    assert all(th.equal(a, b) for a, b in zip(training_latent, model._last_latent))
    rng = th.get_rng_state()
    model.predict(frames[0], state=state, deterministic=True)
    # Deterministic acting draws random numbers only to propagate posterior samples (the authors' evaluation).
    assert th.equal(rng, th.get_rng_state()) == propagate_mean
    # state=None starts an episode: whatever state is passed with episode_start, the result is the same.
    first, _ = model.predict(frames[0], deterministic=True)
    other_state = (np.ones((1, 16)), np.ones((1, 8)), np.ones((1, 1)))
    restarted = model.predict(frames[0], state=other_state, episode_start=np.array([True]), deterministic=True)[0]
    assert np.allclose(first, restarted)
    assert [part.shape for part in state] == [(1, 16), (1, 8), (1, 1)]
    with pytest.raises(ValueError, match="state must be"):
        model.predict(frames[0], state=(np.zeros((1, 16)),))


def test_save_load_restores_actions_and_every_optimizer(tmp_path) -> None:
    model = make_model()
    model.learn(48)
    model.save(tmp_path / "model")
    model.save_replay_buffer(tmp_path / "buffer")
    loaded = CoReSAC.load(tmp_path / "model", env=CuePixelEnv(episode_length=16), device="cpu")
    env = CuePixelEnv(episode_length=16)
    obs, _ = env.reset(seed=0)
    state_a = state_b = None
    for t in range(4):
        th.manual_seed(t)  # the same posterior noise for both filters
        action_a, state_a = model.predict(obs, state=state_a, deterministic=True)
        th.manual_seed(t)
        action_b, state_b = loaded.predict(obs, state=state_b, deterministic=True)
        assert np.array_equal(action_a, action_b)
        obs = env.step(action_a)[0]
    for name in ("model_optimizer", "critic_optimizer", "actor_optimizer"):
        saved, restored = getattr(model.policy, name).state_dict(), getattr(loaded.policy, name).state_dict()
        assert saved["param_groups"] == restored["param_groups"]
        for key, value in saved["state"].items():
            assert th.equal(value["exp_avg"], restored["state"][key]["exp_avg"]), name
    assert th.equal(model.log_ent_coef, loaded.log_ent_coef)
    assert (
        loaded.ent_coef_optimizer.state_dict()["state"][0]["step"]
        == model.ent_coef_optimizer.state_dict()["state"][0]["step"]
    )
    # Resuming after load continues the step and update counts, with the replay buffer reloaded.
    loaded.load_replay_buffer(tmp_path / "buffer")
    assert loaded.replay_buffer.size() == model.replay_buffer.size()
    steps, updates = loaded.num_timesteps, loaded._n_updates
    loaded.learn(32, reset_num_timesteps=False)
    assert loaded.num_timesteps == steps + 32 and loaded._n_updates == updates + 16
    # The interrupted episode was closed in the buffer before the envs were reset.
    assert loaded.replay_buffer.truncated[(model.replay_buffer.pos - 1) % loaded.replay_buffer.buffer_size, 0]


def test_parallel_envs_keep_one_latent_each() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(lambda: CuePixelEnv(episode_length=16), n_envs=2, seed=0)
    model = CoReSAC("CnnPolicy", env, **tiny_kwargs(train_freq=8, learning_starts=32))
    model.learn(96)
    assert model._last_latent[0].shape == (2, 16) and model._last_latent[2].shape == (2, 1)
    assert model._n_updates == 0.5 * (96 - 32)
    assert model.replay_buffer.observations.shape[1] == 2
    actions, state = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (2, 1) and state[0].shape == (2, 16)


def test_policy_saves_and_loads_on_its_own(tmp_path) -> None:
    model = make_model()
    model.policy.save(str(tmp_path / "policy.pt"))
    policy = CoReSACPolicy.load(str(tmp_path / "policy.pt"), device="cpu")
    obs, _ = CuePixelEnv().reset(seed=1)
    assert np.array_equal(policy.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_resumed_learn_continues_exactly() -> None:
    straight = make_model()
    straight.learn(96)
    split = make_model()
    split.learn(48)
    split.learn(48, reset_num_timesteps=False)
    assert split.num_timesteps == straight.num_timesteps == 96
    assert split._n_updates == straight._n_updates
    assert same_parameters(parameters(split), parameters(straight))


def test_cpu_training_is_deterministic_for_a_seed() -> None:
    runs = []
    for seed in (1, 1, 2):
        model = make_model(seed=seed)
        model.learn(64)
        runs.append(parameters(model))
    assert same_parameters(runs[0], runs[1])
    assert not same_parameters(runs[0], runs[2])


def test_callbacks_progress_bar_and_evaluate_policy(tmp_path) -> None:
    model = make_model()
    eval_env = VecTransposeImage(DummyVecEnv([lambda: Monitor(CuePixelEnv(episode_length=16))]))
    eval_callback = EvalCallback(
        eval_env, eval_freq=32, n_eval_episodes=2, log_path=str(tmp_path), best_model_save_path=str(tmp_path), verbose=0
    )
    checkpoint = CheckpointCallback(save_freq=48, save_path=str(tmp_path), save_replay_buffer=True)
    model.learn(64, callback=[eval_callback, checkpoint], progress_bar=True)
    assert len(eval_callback.evaluations_results) == 2
    assert (tmp_path / "best_model.zip").exists() and (tmp_path / "rl_model_48_steps.zip").exists()
    assert (tmp_path / "rl_model_replay_buffer_48_steps.pkl").exists()
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)
    CoReSAC.load(tmp_path / "rl_model_48_steps", device="cpu")  # loads without an env


def test_multi_input_policy_concatenates_the_vector() -> None:
    model = CoReSAC("MultiInputPolicy", CueDictEnv(episode_length=16), **tiny_kwargs())
    extractor = model.policy.features_extractor
    assert extractor.image_key == "image" and extractor.vector_keys == ["proprio"]
    # The vector goes through its own MLP (the authors' [200, 200, 200], ELU) into the observation features.
    assert extractor.vector_encoder[0].in_features == 3 and extractor.feature_dim == 16 + 200
    assert extractor.rssm.obs_mlp[0].in_features == 16 + 200
    assert model.policy.observation_decoder[-2].out_features == 16 + 200
    model.learn(64)
    assert model._n_updates > 0
    obs, _ = CueDictEnv(episode_length=16).reset(seed=0)
    action, state = model.predict(obs, deterministic=True)
    assert action.shape == (1,) and state[0].shape == (1, 16)
    with pytest.raises(ValueError, match="MultiInputPolicy"):
        CoReSAC("CnnPolicy", CueDictEnv(), **tiny_kwargs())


@pytest.mark.parametrize(
    "options",
    [
        dict(contrastive_from="posterior"),
        dict(contrastive_negatives="same_sequence"),
        dict(reward_coef=0.0, inverse_dynamics_coef=0.0),
        dict(critic_grads_into_model=False),
        dict(critic_model_update="joint"),
        dict(representation_loss="reconstruction"),
        dict(free_nats=0.0, kl_balance=0.8, reward_loss="mse", inverse_dynamics_loss="squared"),
        dict(kl_balance=None),
        dict(mixed_precision="bf16"),
        dict(ent_coef=0.05),
        dict(ent_coef="auto_0.1", ent_coef_update="sb3"),
    ],
    ids=lambda options: ",".join(options),
)
def test_ablation_options_train(options) -> None:
    model = make_model(learning_starts=16, **options)
    output = LoggedKeys()
    model.set_logger(Logger(None, [output]))
    model.learn(48, log_interval=1)  # logs are dumped at episode ends, before that episode's updates
    assert model._n_updates == 16
    if options.get("representation_loss") == "reconstruction":
        assert "train/reconstruction_loss" in output.keys and "train/contrastive_loss" not in output.keys
    if options.get("reward_coef") == 0.0:
        assert "train/reward_loss" not in output.keys and "train/inverse_dynamics_loss" not in output.keys
    assert all(np.isfinite(v).all() for v in output.values.values())


def test_critic_gradients_reach_the_encoder_only_when_enabled() -> None:
    for into_model in (True, False):
        model = make_model(
            learning_starts=16,
            critic_grads_into_model=into_model,
            contrastive_coef=0.0,
            kl_coef=0.0,
            reward_coef=0.0,
            inverse_dynamics_coef=0.0,
        )
        model.learn(16)
        before = model.policy.features_extractor.encoder.convs[0].weight.clone()
        model.gradient_steps = 1
        model.train(1, 4)
        moved = not th.equal(before, model.policy.features_extractor.encoder.convs[0].weight)
        assert moved == into_model


def test_gating_masks_come_out_for_pictures() -> None:
    kwargs = tiny_kwargs()
    kwargs["policy_kwargs"]["features_extractor_kwargs"]["gating"] = True
    model = CoReSAC("CnnPolicy", CuePixelEnv(), **kwargs)
    model.learn(48)
    frames = np.stack([CuePixelEnv().reset(seed=s)[0] for s in range(3)])
    masks = model.policy.gating_masks(frames)
    assert masks.shape == (3, 20, 20) and ((masks > 0) & (masks < 1)).all()
    with pytest.raises(RuntimeError, match="gating"):
        make_model().policy.gating_masks(frames)


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="crop_size=84"):
        CoReSAC("CnnPolicy", CuePixelEnv(size=64), device="cpu")
    with pytest.raises(ValueError, match="contrastive_from"):
        make_model(contrastive_from="future")
    with pytest.raises(ValueError, match="sequence_length"):
        make_model(sequence_length=1)
    with pytest.raises(TypeError, match="SequenceReplayBuffer"):
        from stable_baselines3.common.buffers import ReplayBuffer

        make_model(replay_buffer_class=ReplayBuffer)
    with pytest.raises(ValueError, match="uint8 image"):
        import gymnasium as gym

        CoReSAC("CnnPolicy", gym.make("Pendulum-v1"), device="cpu")
    assert CoReSAC.policy_aliases["CnnPolicy"] is CoReSACPolicy
    with pytest.raises(ValueError, match="(?s)MlpPolicy.*CnnPolicy.*MultiInputPolicy.*pixels"):
        CoReSAC("MlpPolicy", CuePixelEnv(), device="cpu")
    with pytest.raises(ValueError, match="kl_balance"):
        make_model(kl_balance=2.0)


def test_an_interrupted_training_phase_finishes_its_updates_after_save_and_load(tmp_path, monkeypatch) -> None:
    """Ctrl-C inside a phase of 6 updates after 2: the 4 left (the cut one again in full) run in the next phase,
    also in a model saved then and loaded back, so a resumed run makes as many updates as an uninterrupted one."""
    env = CuePixelEnv()
    model = CoReSAC("CnnPolicy", env, **tiny_kwargs(gradient_steps=6, buffer_size=200))
    model.learn(60)
    from sb3_core import update

    real_update, calls = update.gradient_update, []

    def interrupted_on_the_third(*args, **kwargs) -> dict:
        calls.append(args)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_update(*args, **kwargs)

    monkeypatch.setattr(update, "gradient_update", interrupted_on_the_third)
    before = model._n_updates
    with pytest.raises(KeyboardInterrupt):
        model.train(gradient_steps=6, batch_size=4)
    assert model._n_updates == before + 2 and model._pending_updates == 4
    monkeypatch.undo()  # the real update again, before saving
    model.save(tmp_path / "stopped")
    loaded = CoReSAC.load(tmp_path / "stopped", env=env, buffer_size=200, device="cpu")
    loaded.replay_buffer = model.replay_buffer
    loaded.set_logger(model.logger)
    assert loaded._pending_updates == 4
    loaded.train(gradient_steps=6, batch_size=4)
    assert loaded._n_updates == before + 2 + 4 + 6 and loaded._pending_updates == 0


@pytest.mark.parametrize("option", [{"critic_model_update": "joint"}, {"critic_grads_into_model": False}])
def test_critic_model_learning_rate_that_would_do_nothing_is_refused(option) -> None:
    with pytest.raises(ValueError, match="critic_model_learning_rate=0.001 would do nothing"):
        CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(critic_model_learning_rate=1e-3, **option))


@pytest.mark.parametrize(
    "options, refused",
    [
        (dict(reconstruction_coef=2.0), "reconstruction_coef"),
        (dict(representation_loss="reconstruction", contrastive_from="posterior"), "contrastive_from"),
        (
            dict(representation_loss="reconstruction", inverse_temperature_learning_rate=1e-3),
            "inverse_temperature_learning_rate",
        ),
        (dict(reward_coef=0.0, reward_loss="mse"), "reward_loss"),
        (dict(inverse_dynamics_coef=0.0, inverse_dynamics_loss="squared"), "inverse_dynamics_loss"),
        (dict(ent_coef=0.05, ent_coef_update="sb3"), "ent_coef_update"),
        (dict(ent_coef=0.05, ent_coef_learning_rate=3e-4), "ent_coef_learning_rate"),
        (dict(ent_coef="auto_0.1", initial_log_ent_coef=0.0), "initial_log_ent_coef"),
    ],
)
def test_an_option_that_would_do_nothing_is_refused_by_name(options, refused) -> None:
    """The constructor and the CLI's early check (``check_options`` without an env) refuse it with the same line."""
    with pytest.raises(ValueError, match=f"^{refused}=.* would do nothing: ") as raised:
        CoReSAC.check_options(options)
    with pytest.raises(ValueError, match=f"^{refused}=") as built:
        CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(**options))
    assert str(raised.value) == str(built.value)


def test_options_that_are_used_pass_the_check() -> None:
    for options in [
        {},
        dict(representation_loss="reconstruction", reconstruction_coef=2.0),
        dict(ent_coef="auto_0.1", ent_coef_update="sb3"),
        dict(reward_coef=0.0),
        dict(ent_coef=0.05),
    ]:
        CoReSAC.check_options(options)


def test_every_checked_option_is_a_keyword_and_its_refusal_names_it() -> None:
    import inspect

    from sb3_core.core_sac import OPTION_CHECKS
    from sb3_core.errors import OptionError

    assert set(OPTION_CHECKS) <= set(inspect.signature(CoReSAC.__init__).parameters)
    assert CoReSAC.checked_options == set(OPTION_CHECKS)
    for options, name in [
        (dict(kl_balance=2.0), "kl_balance"),
        (dict(ent_coef=0.1, ent_coef_update="sb3"), "ent_coef_update"),
    ]:
        with pytest.raises(OptionError) as refused:
            CoReSAC.check_options(options)
        assert refused.value.option == name and str(refused.value).startswith(name)
