"""The packaged rl_zoo3 configs: generated from the registry, one entry per ID, the paper's protocol, and they build."""

from __future__ import annotations

import gymnasium as gym
import pytest
import yaml

import distracting_envs  # noqa: F401  (registers the IDs)
from distracting_envs.registry import all_envs
from sb3_core import PAPER_EQUATIONS
from sb3_core.zoo import protocol
from sb3_core.zoo.config_files import ConfigError, config_dir, resolve_conf_file
from sb3_core.zoo.defaults import REQUIRED_KEYS, constructor_defaults, same_value, with_defaults
from sb3_core.zoo.hyperparams import algorithm_class, check_hyperparams, load_hyperparams, split_hyperparams
from test_zoo_toy_env import one_torch_thread  # noqa: F401  (fixture)
from zoo_configs.generate import CPU_DOOR_IDS, CPU_IDS, SPECS, group_name


def _entries(name: str) -> dict:
    config = yaml.safe_load((config_dir() / f"{name}.yml").read_text())
    return {key: value for key, value in config.items() if not key.startswith("x-")}


def _algo(name: str) -> str:
    return name.split("-")[0]  # coresac, radsac or sac


def _effective(name: str) -> dict:
    """Every entry of a shipped file with its constructor defaults filled in: what it trains with."""
    cls = algorithm_class(_algo(name))
    return {env_id: with_defaults(entry, cls) for env_id, entry in _entries(name).items()}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_shipped_yaml_equals_the_generator(name):
    spec = SPECS[name]
    assert (config_dir() / f"{name}.yml").read_text() == spec.render(), "run python -m zoo_configs.generate"
    assert _entries(name) == spec.entries()


def _repeated_defaults(entry: dict, algo_class: type) -> list[str]:
    """The keys of an entry (and of its policy_kwargs and features_extractor_kwargs) at their constructor default."""
    import inspect

    def same(mapping: dict, defaults: dict, prefix: str, keep=frozenset()) -> list[str]:
        return [
            f"{prefix}{key}: {value!r}"
            for key, value in mapping.items()
            if key not in keep and key in defaults and same_value(value, defaults[key])
        ]

    def own(cls: type) -> dict:
        return {
            name: p.default
            for name, p in inspect.signature(cls.__init__).parameters.items()
            if p.default is not inspect.Parameter.empty
        }

    found = same(entry, constructor_defaults(algo_class), "", REQUIRED_KEYS)
    policy_class = algo_class.policy_aliases[entry.get("policy", "CnnPolicy")]
    policy_kwargs = entry.get("policy_kwargs") or {}
    if "kwargs" not in inspect.signature(policy_class.__init__).parameters:  # RADSACPolicy fills its own in code
        found += same(policy_kwargs, own(policy_class), "policy_kwargs.", frozenset({"features_extractor_kwargs"}))
        extractor = policy_kwargs.get("features_extractor_class", own(policy_class).get("features_extractor_class"))
        extractor_kwargs = policy_kwargs.get("features_extractor_kwargs") or {}
        found += same(extractor_kwargs, own(extractor), "policy_kwargs.features_extractor_kwargs.")
    return found


@pytest.mark.parametrize("name", sorted(SPECS))
def test_no_entry_repeats_a_constructor_default(name):
    """A config holds ``policy``, the per-task and protocol keys and what the config chooses: a key at the
    algorithm's signature default (or, in policy_kwargs, the policy's or its extractor's) is left out."""
    cls = algorithm_class(_algo(name))
    repeated = {env_id: found for env_id, entry in _entries(name).items() if (found := _repeated_defaults(entry, cls))}
    assert not repeated, f"{name}.yml repeats constructor defaults: {dict(list(repeated.items())[:3])}"


def test_the_default_check_sees_a_repeated_default():
    from sb3_core import CoReSAC

    entry = {
        "policy": "CnnPolicy",
        "batch_size": 32,
        "sequence_length": 16,
        "policy_kwargs": {
            "log_std_max": 2.0,
            "net_arch": [256],
            "features_extractor_kwargs": {"crop_size": 84, "stochastic_dim": 32},
        },
    }
    assert _repeated_defaults(entry, CoReSAC) == [
        "batch_size: 32",
        "policy_kwargs.log_std_max: 2.0",
        "policy_kwargs.features_extractor_kwargs.crop_size: 84",
    ]
    # A value of another type is another value: 1 is not reward_coef's 1.0, 0 is not optimize_memory_usage's False.
    assert _repeated_defaults({"policy": "CnnPolicy", "reward_coef": 1, "optimize_memory_usage": 0}, CoReSAC) == []


@pytest.mark.parametrize("name", sorted(SPECS))
def test_entries_with_the_defaults_filled_in_are_what_the_generator_means(name):
    """Loading the file and filling in the constructor defaults gives the generator's whole hyperparameters, key
    for key (a key left out that was not at its default, or a merge key that let a family value through, fails)."""
    meant = SPECS[name].hyperparameters()
    effective = _effective(name)
    assert set(effective) == set(meant)
    for env_id, hyperparams in effective.items():
        assert hyperparams.keys() == meant[env_id].keys(), env_id
        different = [key for key in hyperparams if not same_value(hyperparams[key], meant[env_id][key])]
        assert not different, f"{env_id} in {name}.yml: {different}"


@pytest.mark.parametrize("algo", ["coresac", "sac"])
def test_every_registered_id_has_an_entry_with_the_paper_protocol(algo):
    entries = _entries(algo)
    registered = [e for e in all_envs()]
    assert set(entries) == {e.id for e in registered}
    assert all(e.id in gym.registry for e in registered)
    for env in registered:
        entry = entries[env.id]
        # 500K environment (physics) steps, counted by rl_zoo3 in agent steps.
        assert entry["n_timesteps"] * protocol.action_repeat(env.id) == protocol.PAPER_ENV_STEPS
        assert entry["eval_freq"] * protocol.action_repeat(env.id) == protocol.EVAL_EVERY_ENV_STEPS
        if env.family == "dcs":
            assert entry["eval_env_kwargs"] == {"split": "validation"}
            assert entry["env_kwargs"] == {"height": 100, "width": 100, "render_height": 240, "render_width": 320}
    assert entries["DCS/cartpole-swingup-dynamic-medium-v0"]["n_timesteps"] == 62_500  # action repeat 8
    assert entries["DCS/walker-walk-clean-v0"]["n_timesteps"] == 250_000  # action repeat 2
    assert entries["Robosuite/door-jaco-color-lighting-camera-pixels-v0"]["policy"] == "CnnPolicy"
    assert entries["Robosuite/door-jaco-color-lighting-camera-v0"]["policy"] == "MultiInputPolicy"


def test_coresac_entries_carry_the_paper_hyperparameters():
    from sb3_core import CoReSAC

    entry = with_defaults(load_hyperparams("DCS/cheetah-run-dynamic-medium-v0"), CoReSAC)
    assert (entry["batch_size"], entry["sequence_length"], entry["buffer_size"]) == (32, 32, 100_000)
    assert (entry["learning_rate"], entry["critic_learning_rate"], entry["actor_learning_rate"]) == (3e-4, 1e-3, 1e-3)
    assert (entry["kl_coef"], entry["reward_coef"], entry["inverse_dynamics_coef"]) == (0.01, 1.0, 1.0)
    assert entry["policy_kwargs"]["features_extractor_kwargs"]["crop_size"] == 84
    assert list(entry["policy_kwargs"]["net_arch"]) == [1024, 1024, 1024]
    paper = with_defaults(load_hyperparams("DCS/cheetah-run-dynamic-medium-v0", conf_file="coresac-paper"), CoReSAC)
    assert {key: paper[key] for key in PAPER_EQUATIONS} == PAPER_EQUATIONS
    assert {key: value for key, value in paper.items() if key not in PAPER_EQUATIONS} == {
        key: value for key, value in entry.items() if key not in PAPER_EQUATIONS
    }


@pytest.mark.parametrize("name", sorted(SPECS))
def test_every_entry_passes_the_constructor_checks(name):
    cls = algorithm_class(_algo(name))
    for env_id, entry in _entries(name).items():
        check_hyperparams(entry, cls, where=f"{env_id} in {name}.yml")


def _one_id_per_group(name: str) -> list[str]:
    seen, ids = set(), []
    for env in all_envs():
        if env.id in _entries(name) and group_name(env) not in seen:
            seen.add(group_name(env))
            ids.append(env.id)
    return ids


_CONSTRUCT = [("coresac", i) for i in _one_id_per_group("coresac")] + [
    ("coresac-cpu", CPU_IDS[1]),
    ("coresac-cpu", "Robosuite/door-panda-color-lighting-v0"),
    ("coresac-cpu", "Robosuite/door-jaco-color-lighting-pixels-v0"),
    ("sac", "DCS/cartpole-swingup-clean-v0"),
    ("sac-cpu", CPU_IDS[1]),
    ("radsac", "DCS/cartpole-swingup-clean-v0"),
    ("radsac-cpu", CPU_IDS[1]),
]


@pytest.mark.parametrize("name,env_id", _CONSTRUCT)
def test_entries_construct_a_model(name, env_id, monkeypatch):
    """Build the model exactly as configured (no reset, no training): shapes, sizes and kwargs all fit."""
    import torch

    # Orthogonal init of the 1024-wide layers (a QR each) is most of the construction time; values do not matter here.
    def cheap_init(tensor, gain=1.0, generator=None):
        with torch.no_grad():
            return tensor.normal_()

    monkeypatch.setattr(torch.nn.init, "orthogonal_", cheap_init)
    algo = _algo(name)
    model_kwargs, run = split_hyperparams(load_hyperparams(env_id, algo, conf_file=name))
    meant = _effective(name)[env_id]
    env = gym.make(env_id, **run["env_kwargs"])
    try:
        model = algorithm_class(algo)(env=env, device="cpu", **model_kwargs)
        assert (model.batch_size, model.buffer_size) == (meant["batch_size"], meant["buffer_size"])
        if algo == "coresac":
            extractor = model.policy.features_extractor
            assert extractor.crop_size == meant["policy_kwargs"]["features_extractor_kwargs"]["crop_size"]
            assert model.sequence_length == meant["sequence_length"]
        if algo == "radsac":
            assert model.replay_buffer.crop_size == model.policy.actor.features_extractor.crop_size
            assert model.crop_size == meant["crop_size"] < run["env_kwargs"]["height"]
    finally:
        env.close()


def test_load_hyperparams_errors_name_the_problem():
    with pytest.raises(ConfigError, match=r"no entry for env ID 'DCS/cartpole-swingup-clen-v0'.*did you mean"):
        load_hyperparams("DCS/cartpole-swingup-clen-v0", check=False)
    with pytest.raises(ConfigError, match="no packaged config"):
        resolve_conf_file(None, "ppo")
    assert resolve_conf_file("coresac-cpu").endswith("coresac-cpu.yml")


def test_resolve_conf_file_yaml_only_refuses_a_conf_that_names_no_yaml_before_looking_it_up(tmp_path):
    """``yaml_only`` (the sweep's): a packaged name or a .yml/.yaml path resolves as before; a module name, a .py file
    or an unknown name is a ConfigError naming the conf and what is accepted, and no module is imported."""
    import sys

    script = tmp_path / "evil.py"
    script.write_text("hyperparams = {}\n")
    sys.modules.pop("this", None)  # importing it prints the Zen of Python
    for conf in ("this", "this.zen", str(script), "coresac-cpux"):
        with pytest.raises(ConfigError) as refused:
            resolve_conf_file(conf, "coresac", yaml_only=True)
        message = str(refused.value)
        assert message.startswith(f"conf {conf!r} is neither a packaged config (") and "coresac-cpu, " in message
        assert "nor a .yml/.yaml file" in message and "YAML only" in message, message
    assert "this" not in sys.modules
    assert resolve_conf_file(str(script)) == str(script)  # without it, rl_zoo3 gets the Python file
    packaged = str(config_dir() / "coresac-cpu.yml")
    assert resolve_conf_file("coresac-cpu", yaml_only=True) == resolve_conf_file("coresac-cpu") == packaged
    assert resolve_conf_file(None, "coresac", yaml_only=True) == str(config_dir() / "coresac.yml")
    mine = tmp_path / "mine.yaml"
    mine.write_text("{}\n")
    assert resolve_conf_file(str(mine), yaml_only=True) == str(mine)
    with pytest.raises(ConfigError, match="no such file"):  # YAML by its name, but not there
        resolve_conf_file(str(tmp_path / "none.yml"), yaml_only=True)


def test_train_defaults_conf_to_the_packaged_file():
    from sb3_core.zoo.train import prepare_argv

    argv, explicit, run_config = prepare_argv(
        ["--algo", "coresac", "--env", "DCS/cartpole-swingup-clean-v0", "--eval-freq", "5"]
    )
    assert argv[-4:-2] == ["--conf-file", str(config_dir() / "coresac.yml")] and explicit == {"eval_freq"}
    assert argv[-2:] == ["--num-threads", "1"]  # right for acting; rl_zoo3's default is torch's
    assert run_config is None
    argv, _, _ = prepare_argv(["--algo", "sac", "--env", "DCS/cartpole-swingup-clean-v0", "-conf", "coresac-cpu"])
    assert argv[argv.index("-conf") + 1] == str(config_dir() / "coresac-cpu.yml")
    # Algorithms without a packaged file keep rl_zoo3's own default config.
    argv = ["--algo", "ppo", "--env", "CartPole-v1", "--num-threads", "2"]
    assert prepare_argv(argv)[0] == argv


def test_cpu_sac_baseline_shares_the_cpu_protocol_of_coresac():
    coresac, sac = _effective("coresac-cpu"), _effective("sac-cpu")
    assert set(coresac) - set(CPU_DOOR_IDS) == set(sac) == set(CPU_IDS)
    for env_id in CPU_IDS:
        shared = (
            "env_kwargs",
            "eval_env_kwargs",
            "n_timesteps",
            "eval_freq",
            "n_eval_episodes",
            "buffer_size",
            "learning_starts",
            "save_freq",
        )
        assert {key: sac[env_id][key] for key in shared} == {key: coresac[env_id][key] for key in shared}


@pytest.mark.parametrize("name", ["coresac-cpu", "radsac-cpu", "sac-cpu"])
def test_cpu_configs_cover_the_six_tasks_at_100k_environment_steps_with_the_whole_run_in_the_buffer(name):
    entries = {env_id: entry for env_id, entry in _entries(name).items() if env_id.startswith("DCS/")}
    tasks = {
        env_id.removeprefix("DCS/").removesuffix("-clean-v0").removesuffix("-dynamic-medium-v0") for env_id in entries
    }
    assert tasks == {
        "ball_in_cup-catch",
        "cartpole-swingup",
        "cheetah-run",
        "finger-spin",
        "reacher-easy",
        "walker-walk",
    }
    assert {env_id.split("-", 2)[-1] for env_id in entries} == {"clean-v0", "dynamic-medium-v0"}
    repeats = {"cartpole": 8, "ball_in_cup": 4, "cheetah": 4, "reacher": 4, "finger": 2, "walker": 2}
    for env_id, entry in entries.items():
        repeat = repeats[env_id.removeprefix("DCS/").split("-")[0]]
        assert protocol.action_repeat(env_id) == repeat
        assert entry["n_timesteps"] * repeat == 100_000 and entry["buffer_size"] == entry["n_timesteps"], env_id
        assert entry["eval_freq"] * repeat == 10_000 and entry["eval_env_kwargs"] == {"split": "validation"}
    # Everything but the schedule and the buffer is the cartpole entry's.
    schedule = ("n_timesteps", "eval_freq", "save_freq", "buffer_size")
    cartpole = {k: v for k, v in entries["DCS/cartpole-swingup-dynamic-medium-v0"].items() if k not in schedule}
    for env_id, entry in entries.items():
        assert {k: v for k, v in entry.items() if k not in schedule} == cartpole, env_id


def test_the_cpu_door_config_halves_the_papers_image_sides_and_holds_the_whole_200k_run():
    """coresac-cpu has every door ID (and only coresac-cpu): the paper's 256 px render, 144 px box and 128 px crops
    halved, its two stride-2 convs, 200K steps with 10 evaluation episodes every 20K, the buffer the whole run."""
    entries, paper = _entries("coresac-cpu"), _entries("coresac")
    assert set(CPU_DOOR_IDS) <= set(entries) and len(CPU_DOOR_IDS) == 12
    assert not set(CPU_DOOR_IDS) & (set(_entries("sac-cpu")) | set(_entries("radsac-cpu")))
    for env_id in CPU_DOOR_IDS:
        entry, reference = entries[env_id], paper[env_id]
        extractor = entry["policy_kwargs"]["features_extractor_kwargs"]
        reference_extractor = reference["policy_kwargs"]["features_extractor_kwargs"]
        assert entry["env_kwargs"]["render_size"] * 2 == reference["env_kwargs"]["render_size"] == 256
        assert [2 * v for v in entry["env_kwargs"]["crop_box"]] == reference["env_kwargs"]["crop_box"]
        assert extractor["crop_size"] * 2 == reference_extractor["crop_size"] == 128
        assert extractor["cnn_strides"] == reference_extractor["cnn_strides"] == [2, 2, 1, 1, 1]
        assert (
            entry["policy"]
            == reference["policy"]
            == ("CnnPolicy" if env_id.endswith("-pixels-v0") else "MultiInputPolicy")
        )
        assert entry["n_timesteps"] == entry["buffer_size"] == 200_000
        assert entry["eval_freq"] == entry["save_freq"] == 20_000 and entry["n_eval_episodes"] == 10
        assert "eval_env_kwargs" not in entry  # the door has no video split
