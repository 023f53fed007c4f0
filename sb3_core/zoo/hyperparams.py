"""One env ID's hyperparameter entry (``zoo_configs/*.yml``), loaded, checked and split without rl_zoo3.

Each YAML file maps a registered env ID to one entry in rl_zoo3's format (the files are found and read by
:mod:`sb3_core.zoo.config_files`, the defaults an entry leaves out are :mod:`sb3_core.zoo.defaults`', and a value is
checked against its constructor annotation by :mod:`sb3_core.zoo.signatures`). Keys fall in three groups:

* keys rl_zoo3 consumes (``n_timesteps``, ``env_kwargs``, ``n_envs``, ``frame_stack``, ...);
* protocol keys that ``sb3_core.zoo.train`` consumes and plain rl_zoo3 does not know (:data:`RUN_KEYS`):
  ``eval_env_kwargs`` (merged over ``env_kwargs`` for the evaluation env), ``eval_freq``, ``n_eval_episodes`` and
  ``save_freq`` (defaults for the CLI flags of the same meaning);
* everything else: keyword arguments of the algorithm's constructor.

Outside rl_zoo3::

    from sb3_core import CoReSAC
    from sb3_core.zoo.hyperparams import load_hyperparams
    from sb3_core.zoo.hyperparams import split_hyperparams

    model_kwargs, run = split_hyperparams(load_hyperparams("DCS/cartpole-swingup-clean-v0"))
    env = gym.make("DCS/cartpole-swingup-clean-v0", **run["env_kwargs"])
    CoReSAC(env=env, **model_kwargs).learn(run["n_timesteps"])
"""

from __future__ import annotations

import collections.abc
import copy
import difflib
import importlib
import inspect
import os
import typing
from typing import Any

from sb3_core.zoo.cli import ZOO_ALGOS, is_number_text
from sb3_core.zoo.config_files import ConfigError, no_entry_message, read_config, resolve_conf_file
from sb3_core.zoo.signatures import init_parameters, is_int, matches_annotation, type_name

if typing.TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm

#: Keys that rl_zoo3's ExperimentManager consumes itself (the rest go to the algorithm's constructor).
ZOO_KEYS = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "normalize",
        "frame_stack",
        "env_wrapper",
        "vec_env_wrapper",
        "callback",
        "env_kwargs",
        "monitor_kwargs",
        "noise_type",
        "noise_std",
    }
)

#: Protocol keys consumed by ``sb3_core.zoo.train`` (see the module docstring).
RUN_KEYS = frozenset({"eval_env_kwargs", "eval_freq", "n_eval_episodes", "save_freq"})

#: Constructor arguments rl_zoo3 passes itself; a YAML entry must not set them.
MANAGED_ARGS = frozenset({"env", "tensorboard_log", "seed", "verbose", "device", "_init_setup_model"})

#: Keys whose string values rl_zoo3 ``eval``s (``exp_manager._preprocess_hyperparams``): read as literals instead,
#: by the experiment manager, and checked as literals here.
LITERAL_KEYS = ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "normalize", "monitor_kwargs")

#: Keys rl_zoo3 turns into schedules (``lin_<float>`` strings or numbers).
_SCHEDULE_KEYS = frozenset({"learning_rate", "clip_range", "clip_range_vf", "delta_std"})

#: Value ranges of the common numeric keys, checked before anything is built (SB3 would fail deep inside, after the
#: envs exist, or not at all): key -> (lowest, highest, what is accepted). Other values (e.g. ``eval_freq: -1``,
#: which disables evaluation) are the algorithm's to judge.
VALUE_RANGES: dict[str, tuple[float, float, str]] = {
    "n_timesteps": (1, float("inf"), "an integer >= 1"),
    "n_envs": (1, float("inf"), "an integer >= 1"),
    "frame_stack": (1, float("inf"), "an integer >= 1"),
    "n_eval_episodes": (1, float("inf"), "an integer >= 1"),
    "batch_size": (1, float("inf"), "an integer >= 1"),
    "buffer_size": (1, float("inf"), "an integer >= 1"),
    "learning_starts": (0, float("inf"), "an integer >= 0"),
    "gradient_steps": (-1, float("inf"), "an integer >= 1, 0 (no updates) or -1 (as many as steps collected)"),
    "target_update_interval": (1, float("inf"), "an integer >= 1"),
    "gamma": (0.0, 1.0, "a number in [0, 1]"),
    "tau": (0.0, 1.0, "a number in [0, 1]"),
}

#: Algorithm name -> "module:Class". ``coresac`` and ``radsac`` (SAC+RAD) are this package's; ``sac`` is SB3's.
ALGORITHMS: dict[str, str] = {**ZOO_ALGOS, "sac": "stable_baselines3:SAC"}


def load_hyperparams(
    env_id: str,
    algo: str = "coresac",
    conf_file: str | os.PathLike | None = None,
    check: bool = True,
) -> dict[str, Any]:
    """The hyperparameter entry of one env ID, as rl_zoo3 would read it.

    :param env_id: a registered ID, e.g. ``DCS/cheetah-run-dynamic-medium-v0``.
    :param algo: ``coresac`` or ``sac``; picks the packaged file and the class the entry is checked against.
    :param conf_file: another YAML file, or a packaged name such as ``coresac-cpu``; default ``zoo_configs/{algo}.yml``.
    :param check: check every key and value type against the algorithm's constructor (imports the algorithm).
    :return: a fresh copy of the entry.
    :raises ConfigError: the ID has no entry, or a key or value is wrong.
    """
    path = resolve_conf_file(conf_file, algo)
    config = read_config(path)
    if env_id not in config:
        raise ConfigError(no_entry_message(env_id, path, config, algo, "conf_file=None"))
    entry = copy.deepcopy(config[env_id])
    if not isinstance(entry, dict):
        raise ConfigError(f"entry {env_id!r} in {path} must be a mapping of hyperparameters")
    if check:
        check_hyperparams(entry, algorithm_class(algo), where=f"{env_id} in {path}")
    return entry


def split_hyperparams(hyperparams: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split an entry into constructor kwargs and run settings, converting what rl_zoo3 would convert.

    :param hyperparams: an entry from :func:`load_hyperparams`.
    :return: ``(model_kwargs, run)``; ``run`` holds ``n_timesteps``, ``env_kwargs``, ``eval_env_kwargs`` (already
        merged over ``env_kwargs``) and the other rl_zoo3/protocol keys present.
    """
    model_kwargs: dict[str, Any] = {}
    run: dict[str, Any] = {}
    for key, value in copy.deepcopy(hyperparams).items():
        (run if key in ZOO_KEYS | RUN_KEYS else model_kwargs)[key] = value
    run.setdefault("env_kwargs", {})
    run["eval_env_kwargs"] = {**run["env_kwargs"], **(run.get("eval_env_kwargs") or {})}
    if isinstance(model_kwargs.get("train_freq"), list):
        model_kwargs["train_freq"] = tuple(model_kwargs["train_freq"])
    return model_kwargs, run


def algorithm_class(algo: str) -> type[BaseAlgorithm]:
    """Import the class behind an algorithm name of :data:`ALGORITHMS` (or of rl_zoo3's table when installed)."""
    if algo in ALGORITHMS:
        module, name = ALGORITHMS[algo].split(":")
        return getattr(importlib.import_module(module), name)
    try:
        from rl_zoo3 import ALGOS
    except ImportError:
        ALGOS = {}
    if algo in ALGOS:
        return ALGOS[algo]
    raise ConfigError(f"unknown algorithm {algo!r}; expected one of {', '.join(ALGORITHMS)}")


def check_hyperparams(
    hyperparams: dict[str, Any],
    algo_class: type,
    where: str,
    cli_keys: collections.abc.Collection[str] = (),
    cli_where: str = "from -params",
) -> None:
    """Check every key of an entry and the type of every value against the algorithm's constructor.

    :param hyperparams: an entry (rl_zoo3 format).
    :param algo_class: the algorithm class, e.g. ``CoReSAC``.
    :param where: what to name in the error ("ID in file").
    :param cli_keys: keys whose value came from the command line (``-params``): their errors name ``cli_where``.
    :param cli_where: what to name in the error for those keys.
    :raises ConfigError: naming the first wrong key or value.
    """
    params = init_parameters(algo_class)
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    valid = {name for name in params if name not in MANAGED_ARGS} | ZOO_KEYS | RUN_KEYS

    def source(key: str) -> str:
        return cli_where if key in cli_keys else where

    for key, value in hyperparams.items():
        if key in MANAGED_ARGS:
            raise ConfigError(f"hyperparameter {key!r} ({source(key)}) is set by the command line, not the config")
        if key not in valid:
            if accepts_any:
                continue
            close = difflib.get_close_matches(key, sorted(valid), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"unknown hyperparameter {key!r} for {algo_class.__name__} ({source(key)}){hint}")
        if key in params:
            _check_value(key, value, params[key].annotation, source(key))
    for key in ("n_timesteps", "n_envs", "eval_freq", "n_eval_episodes", "save_freq", "frame_stack"):
        if key in hyperparams and not is_int(hyperparams[key]):
            raise ConfigError(f"hyperparameter {key!r} ({source(key)}) must be an integer, got {hyperparams[key]!r}")
    for key, (lowest, highest, accepted) in VALUE_RANGES.items():
        if key in getattr(algo_class, "checked_options", ()):
            continue  # the algorithm's own check (_check_options) judges it
        value = hyperparams.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and not lowest <= value <= highest:
            raise ConfigError(f"hyperparameter {key!r} ({source(key)}) must be {accepted}, got {value!r}")
    if isinstance(hyperparams.get("learning_rate"), (int, float)) and not hyperparams["learning_rate"] > 0:
        raise ConfigError(
            f"hyperparameter 'learning_rate' ({source('learning_rate')}) must be a number > 0 or 'lin_<number>', "
            f"got {hyperparams['learning_rate']!r}"
        )
    for key in ("env_kwargs", "eval_env_kwargs"):
        if key in hyperparams and not isinstance(hyperparams[key], (dict, type(None))):
            raise ConfigError(f"hyperparameter {key!r} ({source(key)}) must be a mapping, got {hyperparams[key]!r}")
    if isinstance(hyperparams.get("policy_kwargs"), dict) and isinstance(hyperparams.get("policy"), str):
        _check_policy_kwargs(hyperparams["policy_kwargs"], algo_class, hyperparams["policy"], source("policy_kwargs"))
    _check_crop(hyperparams, source)
    _check_options(hyperparams, algo_class, source)


def _check_options(hyperparams: dict[str, Any], algo_class: type, source: Any) -> None:
    """The algorithm's own check of its options (``CoReSAC.check_options``: the constructor's, without an env), so a
    bad value or an option that would do nothing fails before any env is built, with the constructor's message."""
    check = getattr(algo_class, "check_options", None)
    if check is None:
        return
    options = {key: value for key, value in hyperparams.items() if key not in ZOO_KEYS | RUN_KEYS}
    try:
        check(options)
    except ValueError as error:
        raise ConfigError(f"{error} ({source(getattr(error, 'option', ''))})") from None


def _check_crop(hyperparams: dict[str, Any], source: Any) -> None:
    """A crop larger than the configured frames fails here, before any env is built (RADSAC's ``crop_size``,
    CoReSAC's ``policy_kwargs.features_extractor_kwargs.crop_size``)."""
    env_kwargs = hyperparams.get("env_kwargs")
    if not isinstance(env_kwargs, dict) or not all(is_int(env_kwargs.get(k)) for k in ("height", "width")):
        return
    side = min(int(env_kwargs["height"]), int(env_kwargs["width"]))
    policy_kwargs = hyperparams.get("policy_kwargs")
    extractor = policy_kwargs.get("features_extractor_kwargs") if isinstance(policy_kwargs, dict) else None
    crops = {"crop_size": hyperparams.get("crop_size")}
    if isinstance(extractor, dict):
        crops["policy_kwargs"] = extractor.get("crop_size")
    for key, crop in crops.items():
        if is_int(crop) and not 0 < int(crop) <= side:
            raise ConfigError(
                f"hyperparameter crop_size ({source(key)}) must be in [1, {side}] for the "
                f"{env_kwargs['height']}x{env_kwargs['width']} frames of env_kwargs, got {crop}"
            )


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any] | None, where: str) -> None:
    """Check that every env kwarg is a parameter of the env's constructor (skipped if it takes ``**kwargs``).

    :param env_id: a registered ID.
    :param env_kwargs: the kwargs passed to ``gym.make``.
    :param where: what to name in the error.
    :raises ConfigError: naming the first unknown kwarg.
    """
    import gymnasium as gym

    if not env_kwargs:
        return
    try:
        entry_point = gym.spec(env_id).entry_point
        if entry_point is None:  # registered without one: gym.make will report it
            return
        # a "module:name" string or the creator itself, as gym.make takes it
        creator = gym.envs.registration.load_env_creator(entry_point) if isinstance(entry_point, str) else entry_point
        signature = inspect.signature(creator)
    except Exception:  # entry point not importable yet, or no signature: gym.make will report it
        return
    params = signature.parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    gym_kwargs = {"render_mode"}  # handled by gym.make itself
    for key in env_kwargs:
        if key not in params and key not in gym_kwargs:
            close = difflib.get_close_matches(key, list(params), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"unknown env kwarg {key!r} for {env_id} ({where}){hint}")


def _check_policy_kwargs(policy_kwargs: dict[str, Any], algo_class: type, policy: str, where: str) -> None:
    policy_class = getattr(algo_class, "policy_aliases", {}).get(policy)
    if policy_class is None:
        return
    params = init_parameters(policy_class)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    settable = {n for n in params if n not in ("observation_space", "action_space", "lr_schedule")}
    for key, value in policy_kwargs.items():
        if key not in settable:
            close = difflib.get_close_matches(key, sorted(settable), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"unknown policy_kwargs key {key!r} for {policy_class.__name__} ({where}){hint}")
        _check_value(f"policy_kwargs.{key}", value, params[key].annotation, where)


def _check_value(key: str, value: Any, annotation: Any, where: str) -> None:
    if key in LITERAL_KEYS and isinstance(value, str):
        # rl_zoo3 would eval() it; the manager reads it as a literal instead (sb3_core.zoo.safe_files): check that
        # here, so a grid's or config's bad value fails before anything is built.
        from sb3_core.zoo.safe_files import UnsafeFileError, parse_literal

        try:
            parse_literal(value)
        except UnsafeFileError as e:
            raise ConfigError(f"hyperparameter {key!r} ({where}): {e}") from None
        return
    if key in _SCHEDULE_KEYS and isinstance(value, str):
        kind, _, number = value.partition("_")
        if kind == "lin" and is_number_text(number):
            return
        raise ConfigError(
            f"hyperparameter {key!r} ({where}) must be a number or 'lin_<number>', got {value!r}"
            " (YAML reads 3e-4 as text: write 3.0e-4)"
        )
    if matches_annotation(value, annotation) is False:
        raise ConfigError(
            f"hyperparameter {key!r} ({where}) has the wrong type: expected {type_name(annotation)}, got {value!r}"
        )
