"""The classes a config names by their dotted path, checked before rl_zoo3 imports and calls them.

rl_zoo3 reads ``callback``, ``env_wrapper``, ``vec_env_wrapper`` (a name, ``{name: kwargs}`` or a list of those)
and a ``policy`` with a dot as ``module.attribute``, imports the module and calls the attribute: a name in a
colleague's ``config.yml`` such as ``subprocess.call`` would run a shell command. :func:`check_named_classes` checks
every such name first:

* its module must belong to a package of :data:`ALLOWED_PACKAGES` or to one the user passed with
  ``--gym-packages`` (checked before anything is imported: importing a module runs it);
* the attribute must be a class, and a subclass of what the key expects (:func:`expected_bases`: SB3's
  ``BaseCallback``, ``gymnasium.Wrapper``, SB3's ``VecEnvWrapper``, SB3's ``BasePolicy``);
* its keyword arguments must be a mapping.

The names stay strings (``config.yml`` records them so): rl_zoo3 then imports the module this check imported and
finds the same class.
"""

from __future__ import annotations

import importlib
from collections.abc import Collection, Iterator
from typing import Any

#: The packages a name in a config may come from; ``--gym-packages`` adds the user's own.
ALLOWED_PACKAGES = ("gymnasium", "stable_baselines3", "sb3_contrib", "rl_zoo3", "sb3_core", "distracting_envs")


class NamedClassError(ValueError):
    """A config names something other than a class of the kind its key expects: one line naming the key, where
    it was read and what is accepted."""


def expected_bases() -> dict[str, type]:
    """The keys rl_zoo3 resolves by name, and the class each name must be a subclass of."""
    import gymnasium as gym
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.vec_env import VecEnvWrapper

    return {
        "callback": BaseCallback,
        "env_wrapper": gym.Wrapper,
        "vec_env_wrapper": VecEnvWrapper,
        "policy": BasePolicy,
    }


def check_named_classes(
    hyperparams: dict[str, Any],
    where: str,
    packages: Collection[str] = (),
    cli_keys: Collection[str] = (),
    cli_where: str = "from -params",
) -> None:
    """Check every name of :func:`expected_bases`'s keys in an entry (see the module docstring).

    :param hyperparams: an entry (rl_zoo3 format).
    :param where: where the entry was read, for the message (``"ID in FILE"``).
    :param packages: the ``--gym-packages`` given: names may come from them too.
    :param cli_keys: keys whose value came from the command line (``-params``): their errors name ``cli_where``.
    :param cli_where: what to name for those keys.
    :raises NamedClassError: the first name that is refused; nothing of it was imported or called.
    """
    bases = expected_bases()
    for key, base in bases.items():
        if key not in hyperparams or hyperparams[key] is None:
            continue
        source = cli_where if key in cli_keys else where
        if key == "policy":
            # rl_zoo3 imports a policy only when its name has a dot; other names are the algorithm's aliases.
            value = hyperparams[key]
            if isinstance(value, type) or (isinstance(value, str) and "." in value):
                _check_one(key, value, base, source, packages)
            elif not isinstance(value, str):
                raise NamedClassError(f"{key} ({source}): {value!r} is not a policy name; {_accepted(key, base)}")
            continue
        for name, kwargs in _entries(key, hyperparams[key], source, base):
            _check_one(key, name, base, source, packages)
            if not isinstance(kwargs, dict):
                raise NamedClassError(
                    f"{key} ({source}): the arguments of {name} must be a mapping (keyword: value), got {kwargs!r}"
                )


def _entries(key: str, value: Any, source: str, base: type) -> Iterator[tuple[Any, Any]]:
    """The ``(name, kwargs)`` pairs of a key's value as rl_zoo3 reads it: a name, ``{name: kwargs}``, or a list."""
    for item in value if isinstance(value, list) else [value]:
        if isinstance(item, dict):
            if len(item) != 1:
                raise NamedClassError(
                    f"{key} ({source}): {item!r} must map one class name to its arguments; {_accepted(key, base)}"
                )
            yield next(iter(item.items()))
        else:
            yield item, {}


def _check_one(key: str, name: Any, base: type, source: str, packages: Collection[str]) -> None:
    if isinstance(name, type):
        cls = name
    elif isinstance(name, str) and "." in name and all(part.isidentifier() for part in name.split(".")):
        module, _, attribute = name.rpartition(".")
        if not _allowed(module, packages):
            own = module.split(".")[0]
            raise NamedClassError(
                f"{key} ({source}): {name} is not from a package names may come from "
                f"({', '.join(ALLOWED_PACKAGES)}); nothing of it was imported. To use a class of your own package, "
                f"pass --gym-packages {own}"
            )
        try:
            cls = getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as e:
            raise NamedClassError(f"{key} ({source}): cannot import {name} ({e}); {_accepted(key, base)}") from None
    else:
        raise NamedClassError(f"{key} ({source}): {name!r} is not a dotted class name; {_accepted(key, base)}")
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise NamedClassError(
            f"{key} ({source}): {getattr(cls, '__name__', repr(cls))} is not a subclass of {_qualname(base)}, "
            f"so it was not called; {_accepted(key, base)}"
        )


def _allowed(module: str, packages: Collection[str]) -> bool:
    """Whether ``module`` belongs to a package of :data:`ALLOWED_PACKAGES` or of ``packages`` (the module named,
    or one of its submodules)."""
    if module.split(".")[0] in ALLOWED_PACKAGES:
        return True
    return any(module == package or module.startswith(f"{package}.") for package in packages)


def _qualname(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _accepted(key: str, base: type) -> str:
    return (
        f"{key} takes the dotted name of a subclass of {_qualname(base)} (or a list of them, each a name or "
        "{name: {keyword: value}})"
    )
