"""Load and check the packaged hyperparameter YAML (``zoo_configs/*.yml``) without rl_zoo3.

Each YAML file maps a registered env ID to one entry in rl_zoo3's format. Keys fall in three groups:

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
import types
import typing
from pathlib import Path
from typing import Any

import yaml

from sb3_core.zoo.cli import ZOO_ALGOS, is_number_text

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
_MANAGED_ARGS = frozenset({"env", "tensorboard_log", "seed", "verbose", "device", "_init_setup_model"})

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


class ConfigError(ValueError):
    """A configuration mistake the user can fix: the message is one line naming the key, ID or file."""


def config_dir() -> Path:
    """The folder that holds the packaged ``zoo_configs/*.yml``."""
    import zoo_configs

    return Path(zoo_configs.__file__).parent


def resolve_conf_file(conf: str | os.PathLike | None, algo: str = "coresac", *, yaml_only: bool = False) -> str:
    """Turn a ``-conf`` value into a file path.

    :param conf: ``None`` for the packaged ``{algo}.yml``; a bare name such as ``coresac-cpu`` for a packaged file;
        any other value is returned unchanged (a path, or a Python module rl_zoo3 imports).
    :param algo: the algorithm whose packaged config is the default.
    :param yaml_only: accept YAML only: a packaged config's name or a ``.yml``/``.yaml`` path. Decided from the text
        alone, before any module is looked up: rl_zoo3 runs a Python config, and looking up ``a.b`` imports ``a``.
    :return: the path (or module name) rl_zoo3 should read.
    :raises ConfigError: no packaged config for ``algo``; no such file, packaged config or module; with
        ``yaml_only``, a ``conf`` that names no YAML.
    """
    if conf is None:
        path = config_dir() / f"{algo}.yml"
        if not path.is_file():
            raise ConfigError(f"no packaged config for --algo {algo} (looked for {path}); pass -conf FILE")
        return str(path)
    conf = str(conf)
    packaged = config_dir() / f"{conf}.yml"
    if yaml_only and not conf.endswith((".yml", ".yaml")) and not (os.sep not in conf and packaged.is_file()):
        raise ConfigError(
            f"conf {conf!r} is neither a packaged config ({packaged_config_names()}) nor a .yml/.yaml file; "
            "configs are read as YAML only (a Python config would run its code)"
        )
    if not os.path.exists(conf) and os.sep not in conf and packaged.is_file():
        return str(packaged)
    if not os.path.exists(conf) and not is_module(conf):
        raise ConfigError(
            f"-conf {conf}: no such file, packaged config or Python module; packaged configs: {packaged_config_names()}"
        )
    return conf


def packaged_config_names() -> str:
    """The packaged configs' names (``coresac, coresac-cpu, ...``), as error lines list what ``-conf`` accepts."""
    return ", ".join(sorted(p.stem for p in config_dir().glob("*.yml")))


def is_module(name: str) -> bool:
    """Whether ``name`` is an importable module (rl_zoo3 also takes ``-conf`` as a Python module with the
    hyperparameters)."""
    import importlib.util

    if name.endswith((".yml", ".yaml")) or not all(part.isidentifier() for part in name.split(".")):
        return False
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def read_config(conf_file: str) -> dict[str, Any]:
    """Read a whole YAML config (every env ID's entry).

    :param conf_file: path of a ``.yml``/``.yaml`` file.
    :return: the mapping env ID -> entry.
    """
    from sb3_core.zoo.safe_files import UnsafeFileError, load_yaml

    try:
        config = load_yaml(conf_file)  # as data, and bounded: a config may come from anyone
    except FileNotFoundError:
        raise ConfigError(f"config file {conf_file} not found") from None
    except OSError as e:
        raise ConfigError(f"config file {conf_file}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"config file {conf_file} is not valid YAML: {' '.join(str(e).split())}") from None
    except UnsafeFileError as e:
        raise ConfigError(f"config file {e}") from None
    if not isinstance(config, dict):
        raise ConfigError(f"config file {conf_file} must map env IDs to hyperparameter entries")
    return config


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


#: Up to this many IDs, a config that lacks an ID has them all listed in the error.
_LISTED_IDS = 30


def no_entry_message(
    env_id: str, path: str | os.PathLike, config: dict[str, Any], algo: str, default: str | None
) -> str:
    """The error line for an env ID that a config has no entry for: the IDs it has (a CPU config has a few dozen of
    the 162), the closest one, and whether the packaged full config, used without ``-conf``, has the ID.

    :param env_id: the ID asked for.
    :param path: the config file.
    :param config: its entries.
    :param algo: the algorithm, whose packaged ``{algo}.yml`` is the config by default.
    :param default: how to ask for that default (on the command line: "Dropping -conf"); ``None``: not named.
    """
    # ``x-...`` entries are the packaged files' YAML anchors (zoo_configs/generate.py), not IDs.
    ids = sorted(str(key) for key in config if not str(key).startswith("x-"))
    close = difflib.get_close_matches(env_id, ids, n=1)
    message = f"no entry for env ID {env_id!r} in {path}" + (f"; did you mean {close[0]}?" if close else "")
    if len(ids) <= _LISTED_IDS:
        message += f" It has {len(ids)}: {', '.join(ids)}."
    else:
        message += f" It has {len(ids)} IDs."
    full = config_dir() / f"{algo}.yml"
    if default is not None and full.is_file() and os.path.abspath(path) != str(full.resolve()):
        try:
            has_id = env_id in read_config(str(full))
        except ConfigError:
            has_id = False
        if has_id:
            message += f" {default} uses the full config {full}, which has an entry for it."
    return message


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


# ----------------------------------------------------------------------------------------------------------------
# Constructor defaults: the one source of every value an entry leaves out. A packaged entry holds only what differs
# from them (zoo_configs/generate.py writes it with without_defaults); with_defaults gives back what it means.

#: Keys an entry holds even at their constructor default: rl_zoo3 reads ``policy`` itself (a resumed run deletes it).
REQUIRED_KEYS = frozenset({"policy"})

#: Arguments of a policy or a features extractor that its owner passes itself (spaces, schedule, action dimension).
_BUILT_ARGS = frozenset({"observation_space", "action_space", "lr_schedule", "action_dim"})


def constructor_defaults(algo_class: type) -> dict[str, Any]:
    """The default of every keyword of the algorithm's constructor that an entry may set, read from its signature
    (:func:`inspect.signature`); a ``**kwargs`` the class passes on to its base (``RADSAC`` to SB3's ``SAC``) adds the
    base's. Arguments without a default and those the command line sets (``env``, ``seed``, ``device``, ...) are
    left out."""
    return {
        name: p.default
        for name, p in _init_parameters(algo_class).items()
        if p.default is not inspect.Parameter.empty and name not in _MANAGED_ARGS
    }


def _own_defaults(cls: Any) -> dict[str, Any] | None:
    """The keyword defaults a policy's or features extractor's own signature states; ``None`` for what is not a
    class. What a ``**kwargs`` passes on is not read: the class may fill it in code (``RADSACPolicy`` sets its
    extractor so, whose ``crop_size`` ``RADSAC`` sets)."""
    if not isinstance(cls, type):
        return None
    params = init_signature(cls).parameters
    return {
        name: p.default
        for name, p in params.items()
        if p.default is not inspect.Parameter.empty and name not in _BUILT_ARGS
    }


def _nested_defaults(
    algo_class: type, policy: Any, policy_kwargs: dict[str, Any]
) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """The defaults of ``policy_kwargs`` (the policy's signature) and of its ``features_extractor_kwargs`` (the
    signature of the extractor class it names, or of the policy's default one)."""
    policy_class = getattr(algo_class, "policy_aliases", {}).get(policy) if isinstance(policy, str) else policy
    policy_defaults = _own_defaults(policy_class)
    if policy_defaults is None:
        return None, None
    extractor = policy_kwargs.get("features_extractor_class", policy_defaults.get("features_extractor_class"))
    return policy_defaults, _own_defaults(extractor)


def same_value(a: Any, b: Any) -> bool:
    """Equal values of equal types, a list equal to a tuple (YAML has no tuples): ``1`` is not ``1.0`` nor ``True``."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[key], b[key]) for key in a)
    return type(a) is type(b) and a == b


def _drop(mapping: dict[str, Any], defaults: dict[str, Any], keep: frozenset[str] = frozenset()) -> dict[str, Any]:
    return {k: v for k, v in mapping.items() if k in keep or k not in defaults or not same_value(v, defaults[k])}


def with_defaults(hyperparams: dict[str, Any], algo_class: type) -> dict[str, Any]:
    """The hyperparameters an entry means: its own keys, and the constructor default of every key it leaves out, in
    ``policy_kwargs`` (the policy's defaults) and its ``features_extractor_kwargs`` (the extractor's) too.

    :param hyperparams: an entry (rl_zoo3 format).
    :param algo_class: the algorithm class, e.g. ``CoReSAC``.
    :return: a new mapping; a ``policy_kwargs`` string (rl_zoo3 evaluates those) is left as it is.
    """
    out = {**constructor_defaults(algo_class), **copy.deepcopy(hyperparams)}
    given = out.get("policy_kwargs") or {}
    if not isinstance(given, dict):
        return out
    policy_defaults, extractor_defaults = _nested_defaults(algo_class, out.get("policy"), given)
    if policy_defaults is not None:
        policy_kwargs = {**policy_defaults, **given}
        extractor_kwargs = policy_kwargs.get("features_extractor_kwargs") or {}
        if extractor_defaults is not None and isinstance(extractor_kwargs, dict):
            policy_kwargs["features_extractor_kwargs"] = {**extractor_defaults, **extractor_kwargs}
        out["policy_kwargs"] = policy_kwargs
    return out


def without_defaults(hyperparams: dict[str, Any], algo_class: type) -> dict[str, Any]:
    """An entry less every key at its constructor default (:data:`REQUIRED_KEYS` stay): what a config file holds.

    ``policy_kwargs`` and its ``features_extractor_kwargs`` lose their keys at the policy's and the extractor's
    defaults, and a mapping left empty so is left out (both constructors read ``None`` as ``{}``).
    :func:`with_defaults` of the result equals :func:`with_defaults` of ``hyperparams``.
    """
    defaults = constructor_defaults(algo_class)
    out = copy.deepcopy(_drop(hyperparams, defaults, REQUIRED_KEYS))
    given = out.get("policy_kwargs")
    if not isinstance(given, dict):
        return out
    policy_defaults, extractor_defaults = _nested_defaults(algo_class, out.get("policy", defaults.get("policy")), given)
    if policy_defaults is None:
        return out
    policy_kwargs = _drop(given, {k: v for k, v in policy_defaults.items() if k != "features_extractor_kwargs"})
    extractor_kwargs = policy_kwargs.get("features_extractor_kwargs")
    if isinstance(extractor_kwargs, dict) and extractor_defaults is not None:
        policy_kwargs["features_extractor_kwargs"] = _drop(extractor_kwargs, extractor_defaults)
        if extractor_kwargs and not policy_kwargs["features_extractor_kwargs"]:
            del policy_kwargs["features_extractor_kwargs"]
    out["policy_kwargs"] = policy_kwargs
    if given and not policy_kwargs:
        del out["policy_kwargs"]
    return out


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
    params = _init_parameters(algo_class)
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    valid = {name for name in params if name not in _MANAGED_ARGS} | ZOO_KEYS | RUN_KEYS

    def source(key: str) -> str:
        return cli_where if key in cli_keys else where

    for key, value in hyperparams.items():
        if key in _MANAGED_ARGS:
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
        if key in hyperparams and not _is_int(hyperparams[key]):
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
    if not isinstance(env_kwargs, dict) or not all(_is_int(env_kwargs.get(k)) for k in ("height", "width")):
        return
    side = min(int(env_kwargs["height"]), int(env_kwargs["width"]))
    policy_kwargs = hyperparams.get("policy_kwargs")
    extractor = policy_kwargs.get("features_extractor_kwargs") if isinstance(policy_kwargs, dict) else None
    crops = {"crop_size": hyperparams.get("crop_size")}
    if isinstance(extractor, dict):
        crops["policy_kwargs"] = extractor.get("crop_size")
    for key, crop in crops.items():
        if _is_int(crop) and not 0 < int(crop) <= side:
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


# ----------------------------------------------------------------------------------------------------------------
# Type checks against annotations. Only what can be decided is rejected; unknown annotations accept any value.


def _init_parameters(cls: type[Any]) -> dict[str, inspect.Parameter]:
    """The constructor's parameters with resolved annotations. A ``**kwargs`` that a subclass passes on to its base
    (``RADSAC`` to SB3's ``SAC``) is replaced by the base's parameters, so its keys are still checked."""
    own = _own_init_parameters(cls)
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in own.values()):
        return own
    for base in cls.__mro__[1:]:
        if "__init__" in vars(base) and base is not object:
            inherited = _init_parameters(base)
            own = {name: p for name, p in own.items() if p.kind is not inspect.Parameter.VAR_KEYWORD}
            return {**inherited, **own}
    return own


def init_signature(cls: type[Any]) -> inspect.Signature:
    """The signature of ``cls.__init__`` (with ``self``): what the class itself declares, not what ``cls(...)``
    accepts through a metaclass or ``__new__``."""
    return inspect.signature(cls.__init__)


def _own_init_parameters(cls: type[Any]) -> dict[str, inspect.Parameter]:
    signature = init_signature(cls)
    try:
        hints = typing.get_type_hints(cls.__init__)
    except Exception:
        # One unresolvable name (e.g. a type imported only for checkers) fails get_type_hints for the whole
        # signature, which would leave every annotation a string and skip every check: resolve them one by one.
        hints = _annotations_one_by_one(cls.__init__)
    return {
        name: p.replace(annotation=hints.get(name, p.annotation))
        for name, p in signature.parameters.items()
        if name != "self"
    }


def _annotations_one_by_one(function: Any) -> dict[str, Any]:
    """The annotations of ``function`` that resolve in its module; the others are left out (unchecked)."""
    namespace = dict(getattr(function, "__globals__", {}))
    hints = {}
    for name, annotation in getattr(function, "__annotations__", {}).items():
        # typing's own resolution, one annotation at a time (of the installed class's signature, never a file's).
        def single() -> None: ...

        single.__annotations__ = {name: annotation}
        try:
            hints[name] = typing.get_type_hints(single, globalns=namespace)[name]
        except Exception:
            continue
    return hints


def _check_policy_kwargs(policy_kwargs: dict[str, Any], algo_class: type, policy: str, where: str) -> None:
    policy_class = getattr(algo_class, "policy_aliases", {}).get(policy)
    if policy_class is None:
        return
    params = _init_parameters(policy_class)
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
    if _matches(value, annotation) is False:
        raise ConfigError(
            f"hyperparameter {key!r} ({where}) has the wrong type: expected {_type_name(annotation)}, got {value!r}"
        )


def _matches(value: Any, annotation: Any) -> bool | None:
    """``True``/``False`` when the value does or does not fit the annotation, ``None`` when it cannot be told."""
    if annotation is inspect.Parameter.empty or annotation is Any:
        return None
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        results = [_matches(value, arg) for arg in args]
        if any(r is True for r in results):
            return True
        return None if any(r is None for r in results) else False
    if annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return _is_int(value)
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if origin is tuple or annotation is tuple:
        if not isinstance(value, (list, tuple)):
            return False
        if args and Ellipsis not in args:
            if len(args) != len(value):
                return False
            results = [_matches(v, a) for v, a in zip(value, args)]
            return False if any(r is False for r in results) else True
        return True
    if origin in (list, collections.abc.Sequence) or annotation is list:
        return isinstance(value, (list, tuple))
    if origin is dict or annotation is dict:
        return isinstance(value, dict)
    if origin is type:
        return isinstance(value, (str, type))
    if origin is collections.abc.Callable:
        return callable(value)
    return None


def _type_name(annotation: Any) -> str:
    if isinstance(annotation, type):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def _is_int(value: Any) -> typing.TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)
