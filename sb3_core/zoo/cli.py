"""Plug this project into rl_zoo3: algorithm names, the Optuna sampler, and the shared command-line pre-processing.

rl_zoo3 has no plugin hook for algorithms: its ``--algo`` choices are ``list(ALGOS)`` at parse time, and
``train``/``enjoy``/``exp_manager`` share one ``ALGOS`` dict object. So the entry points mutate that dict before
handing over to rl_zoo3 (the pattern rl_zoo3 documents for SBX).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import sys
from typing import Any, NoReturn

#: Algorithms this project ships configs for, as "module:Class".
ZOO_ALGOS: dict[str, str] = {"coresac": "sb3_core.core_sac:CoReSAC", "radsac": "sb3_core.rad_sac:RADSAC"}

#: Why an algorithm could not be imported (shown instead of argparse's "invalid choice").
_UNAVAILABLE: dict[str, str] = {}


def register_algorithms() -> dict[str, type]:
    """Add ``coresac`` and ``radsac`` (when importable) to rl_zoo3's ``ALGOS``, and CoReSAC's sampler to ``HYPERPARAMS_SAMPLER``.

    :return: the algorithms that were registered.
    """
    import rl_zoo3
    import rl_zoo3.hyperparams_opt

    registered = {}
    for name, target in ZOO_ALGOS.items():
        module, cls_name = target.split(":")
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except (ImportError, AttributeError) as e:  # the algorithm is not in this installation (yet)
            _UNAVAILABLE[name] = f"{type(e).__name__}: {e}"
            continue
        rl_zoo3.ALGOS[name] = cls
        registered[name] = cls
    from sb3_core.zoo.hyperparams_opt import convert_coresac_params, sample_coresac_params

    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.setdefault("coresac", sample_coresac_params)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.setdefault("coresac", convert_coresac_params)
    return registered


class KeyValues(argparse.Action):
    """``k1:v1 k2:v2`` -> ``{"k1": v1, "k2": v2}``, each value read as YAML (numbers, booleans, lists, text)."""

    def __call__(self, parser, namespace, values, option_string=None):
        import yaml

        mapping = {}
        for item in values:
            key, sep, value = item.partition(":")
            if not sep:
                parser.error(f"{option_string} {item}: expected key:value")
            mapping[key] = yaml.safe_load(value)
        setattr(namespace, self.dest, mapping)


#: torch threads for the tools that only act (evaluate, video, enjoy): one observation at a time is too little work
#: to split, and on a shared 2-core CPU a second intra-op thread waits on the busy core (README, "Threads").
ACTING_THREADS = 1


def add_num_threads_argument(parser: argparse.ArgumentParser, default: int = ACTING_THREADS) -> None:
    """Add rl_zoo3's ``--num-threads`` option (same name and meaning) to one of our tools' parsers."""
    parser.add_argument(
        "--num-threads",
        type=int,
        default=default,
        help=f"torch intra-op threads (default {default}: right for acting one observation at a time; "
        "-1: torch's default, one per core)",
    )


def set_num_threads(threads: int) -> None:
    """``torch.set_num_threads(threads)`` for a positive count; ``-1`` (or 0) keeps torch's default."""
    if threads > 0:
        import torch

        torch.set_num_threads(threads)


def fail(prog: str, message: str) -> NoReturn:
    """Exit with one error line, the way argparse reports a bad argument."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def pre_parse(argv: list[str], defaults: dict[str, Any] | None = None) -> argparse.Namespace:
    """Read the few options the wrappers act on before rl_zoo3 parses the full command line.

    Unknown options are left for rl_zoo3. Options absent from ``argv`` are ``None``, so callers can tell "given"
    from "rl_zoo3's default".
    """
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default=(defaults or {}).get("algo", "ppo"))
    parser.add_argument("--env", default=None)
    parser.add_argument("-conf", "--conf-file", default=None)
    parser.add_argument("-i", "--trained-agent", default=None)
    parser.add_argument("--gym-packages", nargs="+", default=[])
    parser.add_argument("--eval-freq", default=None)
    parser.add_argument("--eval-episodes", default=None)
    parser.add_argument("--save-freq", default=None)
    parser.add_argument("-n", "--n-timesteps", default=None)
    parser.add_argument("--num-threads", default=None)
    parser.add_argument("--no-render", action="store_true")
    parser.add_argument("-h", "--help", action="store_true")
    args, _ = parser.parse_known_args(argv)
    return args


def check_algo(prog: str, algo: str) -> None:
    """One error line when ``algo`` is ours but could not be imported."""
    if algo in _UNAVAILABLE:
        fail(prog, f"--algo {algo} is not available in this installation ({_UNAVAILABLE[algo]})")


def check_env_id(prog: str, env_id: str | None, gym_packages: list[str]) -> None:
    """One error line for an ID that is not registered (after importing ``distracting_envs`` and ``gym_packages``)."""
    import gymnasium as gym

    import distracting_envs  # noqa: F401  (registers DCS/* and Robosuite/*)

    for module in gym_packages:
        importlib.import_module(module)
    if env_id is None or env_id in gym.registry:
        return
    close = difflib.get_close_matches(env_id, list(gym.registry), n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    where = "not registered; `python -m distracting_envs list` prints this project's IDs"
    fail(prog, f"unknown env ID {env_id!r} ({where}){hint}")


def option_values(argv: list[str], names: tuple[str, ...]) -> list[str]:
    """The words after the last of ``names`` in ``argv``, up to the next option (``nargs="+"`` values)."""
    values: list[str] = []
    for i, arg in enumerate(argv):
        if arg in names:
            values = []
            for word in argv[i + 1 :]:
                if word.startswith("-") and not is_number_text(word):
                    break
                values.append(word)
    return values


def is_number_text(word: str) -> bool:
    """Whether ``word`` parses as a float (``-1e-3`` is a value, not an option)."""
    try:
        float(word)
    except ValueError:
        return False
    return True


def remove_option(argv: list[str], names: tuple[str, ...]) -> list[str]:
    """``argv`` without every occurrence of ``names`` and their values (``--name=value`` or the words after it)."""
    out: list[str] = []
    skipping = False
    for word in argv:
        if word in names:
            skipping = True
            continue
        if word.startswith(tuple(f"{name}=" for name in names)):
            skipping = False
            continue
        if skipping and (not word.startswith("-") or is_number_text(word)):
            continue
        skipping = False
        out.append(word)
    return out


def replace_option(argv: list[str], names: tuple[str, ...], value: str) -> list[str]:
    """``argv`` with the value of the first of ``names`` replaced by ``value`` (or the option appended)."""
    out = list(argv)
    for i, arg in enumerate(out):
        for name in names:
            if arg == name and i + 1 < len(out):
                out[i + 1] = value
                return out
            if arg.startswith(name + "="):
                out[i] = f"{name}={value}"
                return out
    return [*out, names[-1], value]
