"""Loading a saved model with one clear error for a file that is missing, not a zip or damaged.

SB3's ``load`` reports these as ``No such file or directory: 'x.zip.zip'`` (it retries with ``.zip`` appended and
names that path), ``Error: the file x wasn't a zip-file``, ``AssertionError: No data found in the saved file`` (no
file name: a zip whose end is lost, where :mod:`zipfile` finds the inner torch archive of ``policy.pth`` instead) or
a bare ``JSONDecodeError`` (a truncated ``data`` member). :func:`check_model_file` looks at the file first (cheaply:
the zip's directory and its small ``data`` member) and raises :class:`ModelFileError`, one line naming the file and
what is accepted; :func:`load_checked` then loads it. ``CoReSAC.load`` and ``RADSAC.load`` go through it, and so do
the tools in ``sb3_core.zoo`` for every algorithm. Loading a file without unpickling it is
:mod:`sb3_core.save_util`'s.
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
        :class:`~sb3_core.model_file.ModelFileError`, one line naming the file and what is accepted (SB3 names
        ``x.zip.zip`` for a missing ``x.zip``, and gives no file name for a damaged one).

        :param path: the model file (``.zip`` is appended when the path itself is not a file) or an open file.
        :param env: the environment to act or keep training in (checked against the saved spaces).
        :param device: where the networks go.
        :param custom_objects: saved attributes to replace instead of loading them (as SB3's).
        :param print_system_info: print the system info of the machine that saved the model.
        :param force_reset: reset the env on the next ``learn`` (as SB3's).
        :param kwargs: attributes to set on the loaded model (as SB3's).
        :raises sb3_core.model_file.ModelFileError: the file is missing or cannot be read as a saved model.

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
