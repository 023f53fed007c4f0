"""Constructor defaults: the one source of every value an entry leaves out. A packaged entry holds only what differs
from them (zoo_configs/generate.py writes it with :func:`without_defaults`); :func:`with_defaults` gives back what it
means."""

from __future__ import annotations

import copy
import inspect
from typing import Any

from sb3_core.zoo.hyperparams import MANAGED_ARGS
from sb3_core.zoo.signatures import init_parameters, init_signature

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
        for name, p in init_parameters(algo_class).items()
        if p.default is not inspect.Parameter.empty and name not in MANAGED_ARGS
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
