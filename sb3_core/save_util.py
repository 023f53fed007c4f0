"""Loading a model zip that may not be yours without unpickling anything of it (:func:`safe_custom_objects`).

SB3's ``load`` unpickles the zip's pickled entries (policy class, spaces, schedules), and a pickle runs whatever code
it names; :func:`safe_custom_objects` gives ``load`` a stand-in for each, read from the text SB3 writes beside it.
The file checks it starts with are :mod:`sb3_core.model_file`'s. It sits above the algorithms (it names their policy
and replay buffer classes), which import :mod:`sb3_core.model_file` only.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
from typing import Any

import numpy as np

from sb3_core.model_file import ModelFileError, check_model_file


def pickled_entries(path: str | os.PathLike | io.BufferedIOBase) -> dict[str, dict[str, Any]]:
    """The entries of a model zip's ``data`` that SB3 stores pickled (cloudpickle), each with the readable text SB3
    writes beside the pickle (``:type:``, ``__module__``, attribute reprs); the pickles themselves are not read.

    :param path: a model zip (a path or an open file).
    """
    with zipfile.ZipFile(check_model_file(path)) as archive:
        data = json.loads(archive.read("data").decode())
    return {
        key: {k: v for k, v in value.items() if k != ":serialized:"}
        for key, value in data.items()
        if isinstance(value, dict) and ":serialized:" in value
    }


def safe_custom_objects(
    path: str | os.PathLike,
    algorithm_class: type,
    observation_space: Any = None,
    action_space: Any = None,
    policy_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``custom_objects`` that stand in for every pickled entry of a model zip, so that ``load`` unpickles nothing
    of it (SB3 unpickles each entry it is not given, and a pickle runs whatever code it names). Use it for a model
    you did not train yourself::

        model = CoReSAC.load(path, custom_objects=safe_custom_objects(path, CoReSAC))
        # or, with the env the model will act in (its spaces are then checked against the zip's):
        custom = safe_custom_objects(path, CoReSAC, env.observation_space, env.action_space)
        model = CoReSAC.load(path, env=env, custom_objects=custom)

    The state dicts (``policy.pth``, the optimizers) are read by torch's weights-only loader either way. What stands
    in: the spaces given (checked against the shapes and dtypes the zip records), the algorithm's own policy and
    replay-buffer classes (the zip names them; a name the algorithm does not have is refused), constant schedules
    at the values the zip records (``learning_rate``, ``lr_schedule``, ...), the constructor's default
    ``train_freq``, and ``None`` for the rest (the last observation and episode-statistics windows, rebuilt by
    ``learn``). So the loaded model acts exactly as saved; to train it further, pass the run's hyperparameters to
    ``load`` as keyword arguments, as ``sb3_core.zoo.train -i`` does.

    :param path: the model zip.
    :param algorithm_class: the class to load it with (``CoReSAC``, ``RADSAC``, ``SAC``, ...).
    :param observation_space: the env's observation space (as the model sees it, e.g. channel-first images);
        ``None``: rebuilt from the shape, dtype and bounds the zip records as text (Box spaces and Dicts of them).
    :param action_space: the env's action space; ``None``: rebuilt from the zip's text, as the observations'.
    :param policy_kwargs: the run's ``policy_kwargs``, needed only when the zip pickled them (they held a class,
        e.g. an activation function); read them from the run's ``config.yml``.
    :raises ModelFileError: the zip names a policy or buffer class the algorithm does not have, its spaces do not
        match the ones given, or its ``policy_kwargs`` are pickled and none were given.
    """
    import inspect

    from stable_baselines3.common.utils import ConstantSchedule

    checked = check_model_file(path)
    objects: dict[str, Any] = {}
    for key, meta in pickled_entries(checked).items():
        if key in ("observation_space", "action_space"):
            space = observation_space if key == "observation_space" else action_space
            if space is None:
                space = recorded_space(checked, key, meta)
            _check_space(checked, key, meta, space)
            objects[key] = space
        elif key == "policy_class":
            # Every algorithm class has policy_aliases; callers pass it as a plain type (hyperparams.algorithm_class).
            objects[key] = _named_class(checked, key, meta, set(algorithm_class.policy_aliases.values()))  # type: ignore[attr-defined]
        elif key == "replay_buffer_class":
            objects[key] = _named_class(checked, key, meta, replay_buffer_classes())
        elif key == "policy_kwargs":
            if policy_kwargs is None:
                raise ModelFileError(
                    f"{checked}: its policy_kwargs are pickled (they hold a class); pass the run's "
                    "policy_kwargs (from its config.yml) to load it without unpickling"
                )
            objects[key] = policy_kwargs
        elif key == "train_freq":
            objects[key] = inspect.signature(algorithm_class).parameters["train_freq"].default
        elif (value := _recorded_constant(meta)) is not None:
            objects[key] = ConstantSchedule(value)
        else:
            objects[key] = None
    return objects


def _recorded_constant(meta: dict[str, Any]) -> float | None:
    """The value of a constant schedule from the text SB3 writes beside it (``val`` or ``ConstantSchedule(val=x)``)."""
    if "val" in meta:
        try:
            return float(meta["val"])
        except (TypeError, ValueError):
            return None
    for text in meta.values():
        match = re.fullmatch(r"ConstantSchedule\(val=([-+0-9.eE]+|inf|nan)\)", str(text))
        if match:
            return float(match[1])
    return None


def _named_class(path: Any, key: str, meta: dict[str, Any], candidates: set[type]) -> type:
    """The class among ``candidates`` that the zip's text names (its module and the owner of its methods)."""
    names = {m[1] for text in meta.values() for m in [re.match(r"<function (\w+)\.", str(text))] if m}
    module = meta.get("__module__")
    for candidate in sorted(candidates, key=lambda c: c.__name__):
        if candidate.__module__ == module and candidate.__name__ in names:
            return candidate
    accepted = ", ".join(sorted(f"{c.__module__}.{c.__name__}" for c in candidates))
    raise ModelFileError(
        f"{path}: its {key} is {module}.{'/'.join(sorted(names)) or '?'}, which is not one of "
        f"{accepted}; it is not loaded (unpickling it would run code from the file)"
    )


def replay_buffer_classes() -> set[type]:
    """The replay buffer classes a model zip may name and a resume pickle may hold: SB3's two and this package's.

    Imported when called: reading a zip's text (:func:`pickled_entries`) needs neither torch nor SB3.
    """
    from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer

    from sb3_core.buffers import SequenceReplayBuffer
    from sb3_core.rad_sac import RandomCropReplayBuffer

    return {ReplayBuffer, DictReplayBuffer, SequenceReplayBuffer, RandomCropReplayBuffer}


def _check_space(path: Any, key: str, meta: dict[str, Any], space: Any) -> None:
    shape, dtype = meta.get("_shape"), meta.get("dtype")
    if shape is not None and list(getattr(space, "shape", None) or []) != list(shape):
        raise ModelFileError(f"{path}: the model's {key} has shape {tuple(shape)}, the env's {space.shape}")
    if dtype is not None and getattr(space, "dtype", None) is not None and str(space.dtype) != str(dtype):
        raise ModelFileError(f"{path}: the model's {key} has dtype {dtype}, the env's {space.dtype}")


_NUMBER = r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+|inf|nan)"
_BOX_REPR = re.compile(rf"Box\(({_NUMBER}), ({_NUMBER}), \(([\d, ]*)\), (\w+)\)")


def recorded_space(path: Any, key: str, meta: dict[str, Any]) -> Any:
    """The Box (or Dict of Boxes) a model zip records as text beside its pickled space, built without unpickling.

    :raises ModelFileError: the text does not give the bounds (a Box whose bounds vary, or another space type).
    """
    from gymnasium import spaces

    kind = str(meta.get(":type:", ""))
    if kind.endswith("spaces.box.Box'>"):
        shape = tuple(int(n) for n in re.findall(r"\d+", str(meta.get("_shape", ""))))
        dtype = np.dtype(str(meta.get("dtype")))
        bounds = [_bound(meta, side, shape) for side in ("low", "high")]
        if all(bound is not None for bound in bounds):
            low, high = (np.broadcast_to(np.asarray(bound, dtype=dtype), shape) for bound in bounds)
            return spaces.Box(low, high, shape, dtype)
    elif kind.endswith("spaces.dict.Dict'>"):
        items = re.findall(rf"'(\w+)': {_BOX_REPR.pattern}", str(meta.get("spaces", "")))
        if items:
            return spaces.Dict({name: _uniform_box(low, high, shape, dtype) for name, low, high, shape, dtype in items})
    raise ModelFileError(
        f"{path}: its {key} ({kind or '?'}) cannot be rebuilt from the text the zip records; pass "
        "the env's spaces (observation_space=, action_space=) to load it without unpickling"
    )


def _uniform_box(low: str, high: str, shape_text: str, dtype_name: str) -> Any:
    from gymnasium import spaces

    shape, dtype = tuple(int(n) for n in re.findall(r"\d+", shape_text)), np.dtype(dtype_name)
    return spaces.Box(np.full(shape, float(low), dtype), np.full(shape, float(high), dtype), shape, dtype)


def _bound(meta: dict[str, Any], side: str, shape: tuple[int, ...]) -> Any:
    """One bound of a recorded Box: its scalar repr, or the array text (abbreviated only where it is uniform)."""
    scalar = str(meta.get(f"{side}_repr", "None"))
    if re.fullmatch(_NUMBER, scalar):
        return float(scalar)
    text = str(meta.get(side, ""))
    numbers = [float(n) for n in re.findall(_NUMBER, text)]
    if not numbers:
        return None
    if "..." in text:  # numpy abbreviates large arrays: only a uniform one can be rebuilt from what is shown
        return numbers[0] if len(set(numbers)) == 1 else None
    return np.asarray(numbers).reshape(shape) if len(numbers) == int(np.prod(shape)) else None
