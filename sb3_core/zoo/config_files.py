"""Find and read the YAML configs (``zoo_configs/*.yml`` or a file given with ``-conf``): which file a ``-conf``
value names, the mapping it holds, and the one-line error for an env ID it has no entry for. What an entry's keys
mean, and their checks, are :mod:`sb3_core.zoo.hyperparams`'s."""

from __future__ import annotations

import difflib
import os
from pathlib import Path
from typing import Any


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
    from sb3_core.zoo.safe_files import load_yaml_file

    config = load_yaml_file(conf_file, "config file", ConfigError)  # as data, bounded: it may come from anyone
    if not isinstance(config, dict):
        raise ConfigError(f"config file {conf_file} must map env IDs to hyperparameter entries")
    return config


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
