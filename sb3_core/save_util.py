"""Loading a saved model with one clear error for a file that is missing, not a zip or damaged.

SB3's ``load`` reports these as ``No such file or directory: 'x.zip.zip'`` (it retries with ``.zip`` appended and
names that path), ``Error: the file x wasn't a zip-file``, ``AssertionError: No data found in the saved file`` (no
file name: a zip whose end is lost, where :mod:`zipfile` finds the inner torch archive of ``policy.pth`` instead) or
a bare ``JSONDecodeError`` (a truncated ``data`` member). :func:`check_model_file` looks at the file first (cheaply:
the zip's directory and its small ``data`` member) and raises :class:`ModelFileError`, one line naming the file and
what is accepted; :func:`load_checked` then loads it. ``CoReSAC.load`` and ``RADSAC.load`` go through it, and so do
the tools in ``sb3_core.zoo`` for every algorithm.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import re
import zipfile
import zlib
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: What a model file must be, said in every :class:`ModelFileError`.
ACCEPTED = "expected a model .zip written by model.save() (SB3's format: a 'data' JSON member and .pth state dicts)"


class ModelFileError(ValueError):
    """A model file that cannot be loaded: missing, not a zip, or damaged. The message is one line naming it."""


def check_model_file(path: str | os.PathLike | io.BufferedIOBase) -> str | os.PathLike | io.BufferedIOBase:
    """The file SB3's ``load`` would open for ``path``, checked: it exists, is a zip and holds a readable ``data``.

    :param path: what ``load`` was given: a path (``.zip`` is appended when the path itself is not a file, as SB3
        does) or an open file, which is passed through unchecked.
    :return: the path to load.
    :raises ModelFileError: no such file, not a zip file, or no readable ``data`` member.
    """
    if not isinstance(path, (str, os.PathLike)):
        return path
    given = pathlib.Path(path)
    file = given if given.is_file() else given.with_name(given.name + ".zip")
    if not file.is_file():
        tried = f" (nor {file.name})" if given.suffix != ".zip" else ""
        raise ModelFileError(f"{given}: no such model file{tried}; {ACCEPTED}")
    try:
        with zipfile.ZipFile(file) as archive:
            if "data" not in archive.namelist():
                raise ModelFileError(f"{file}: the zip holds no 'data' member (truncated or damaged?); {ACCEPTED}")
            json.loads(archive.read("data").decode())
    except ModelFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError) as e:
        raise ModelFileError(f"{file} is not a readable zip file ({e}; truncated or damaged?); {ACCEPTED}") from None
    except (ValueError, UnicodeDecodeError) as e:  # json.JSONDecodeError is a ValueError
        raise ModelFileError(f"{file}: its 'data' member is not valid JSON ({e}; truncated?); {ACCEPTED}") from None
    return path if given.is_file() else file


def load_checked(load: Callable[..., T], path: str | os.PathLike | io.BufferedIOBase, **kwargs: Any) -> T:
    """``load(path, **kwargs)`` after :func:`check_model_file`; damage found only while reading the state dicts
    (a bad CRC, a cut compressed stream) becomes a :class:`ModelFileError` too.

    :param load: a ``load`` classmethod (``SAC.load``, ``CoReSAC.load``'s parent's, ...).
    :param path: the model file.
    :param kwargs: passed to ``load``.
    """
    import pickle

    checked = check_model_file(path)
    try:
        return load(checked, **kwargs)
    except (zipfile.BadZipFile, zlib.error, EOFError) as e:
        raise ModelFileError(f"{checked} is damaged ({type(e).__name__}: {e}); {ACCEPTED}") from e
    except pickle.UnpicklingError as e:
        # torch's weights-only load refused a state dict entry: its message is some 15 lines of advice.
        raise ModelFileError(
            f"{checked}: {_refused_entry(checked)} {_refusal(e)}; torch's weights-only load refused it and nothing "
            "of it ran (a state dict holds tensors and numbers only)"
        ) from None


def _refused_entry(path: Any) -> str:
    """The first ``.pth`` member of a model zip that torch's weights-only load refuses (``"a .pth member"`` when
    none does on a second look, or the file cannot be read again)."""
    import pickle

    import torch as th

    try:
        with zipfile.ZipFile(path) as archive:
            for name in archive.namelist():
                if name.endswith(".pth"):
                    try:
                        th.load(io.BytesIO(archive.read(name)), map_location="cpu", weights_only=True)
                    except pickle.UnpicklingError:
                        return name
    except (OSError, zipfile.BadZipFile, ValueError):
        pass
    return "a .pth member"


def _refusal(error: Exception) -> str:
    """What torch's weights-only unpickler refused, from its message (``... GLOBAL posix.system ...`` -> ``names
    posix.system``), else the line that says why."""
    text = str(error)
    # torch 2.x words it "Unsupported global: GLOBAL posix.system ..." or "unsupported GLOBAL posix.system whose module
    # posix is blocked".
    match = re.search(r"GLOBAL ([\w.]+)", text)
    if match:
        return f"names {match[1]}"
    found = re.search(r"WeightsUnpickler error: ([^\n]+)", text)
    lines = [line for line in text.splitlines() if line.strip()]
    why = found[1] if found else (lines[1] if len(lines) > 1 else text.strip())
    return f"holds what a state dict never does ({why.rstrip('.')})"


SelfLoaded = TypeVar("SelfLoaded", bound="CheckedLoad")


class CheckedLoad:
    """A mixin, listed before the SB3 algorithm class, whose ``load`` checks the file first (:func:`load_checked`).

    ``class CoReSAC(CheckedLoad, SAC)`` keeps SB3's ``load`` and its signature; only a missing, non-zip or damaged
    file now raises :class:`ModelFileError` instead of SB3's ``x.zip.zip`` or nameless errors.
    """

    @classmethod
    def load(
        cls: type[SelfLoaded],
        path: str | os.PathLike | io.BufferedIOBase,
        env: Any = None,
        device: Any = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfLoaded:
        """SB3's ``load``, with the file checked first: a missing, non-zip or damaged file raises
        :class:`~sb3_core.save_util.ModelFileError`, one line naming the file and what is accepted (SB3 names
        ``x.zip.zip`` for a missing ``x.zip``, and gives no file name for a damaged one).

        :param path: the model file (``.zip`` is appended when the path itself is not a file) or an open file.
        :param env: the environment to act or keep training in (checked against the saved spaces).
        :param device: where the networks go.
        :param custom_objects: saved attributes to replace instead of loading them (as SB3's).
        :param print_system_info: print the system info of the machine that saved the model.
        :param force_reset: reset the env on the next ``learn`` (as SB3's).
        :param kwargs: attributes to set on the loaded model (as SB3's).
        :raises sb3_core.save_util.ModelFileError: the file is missing or cannot be read as a saved model.

        SB3's ``load`` unpickles the zip's pickled entries (policy class, spaces, schedules), and a pickle runs
        whatever code it names: load only files you or a trusted party saved, or pass
        ``custom_objects=safe_custom_objects(path, cls)`` (:func:`sb3_core.save_util.safe_custom_objects`), which
        stands in for every pickled entry so that nothing of the file is unpickled; the weights are read by torch's
        weights-only loader either way. The project's tools (evaluate, enjoy, video) always load that way.
        """
        # A mixin: its super() is the SB3 algorithm class listed after it, which mypy does not see from here.
        return load_checked(
            super().load,  # type: ignore[misc]
            path,
            env=env,
            device=device,
            custom_objects=custom_objects,
            print_system_info=print_system_info,
            force_reset=force_reset,
            **kwargs,
        )


# ---------------------------------------------------------------------------------------------------- untrusted files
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

    Imported when called: ``core_sac`` and ``rad_sac`` import this module.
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
