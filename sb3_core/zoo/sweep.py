"""Run a grid of training runs, cells ``(algo, env ID, seed)``, as Ray tasks: on this machine or on a Ray cluster.

    python -m sb3_core.zoo.sweep -f sweeps/cpu --algo coresac --env DCS/cartpole-swingup-clean-v0 \\
        DCS/cartpole-swingup-dynamic-medium-v0 --seed 0 1 2 -conf coresac-cpu
    python -m sb3_core.zoo.sweep -f sweeps/cpu --grid grid.yml --cpus-per-run 1   # variants, per-variant configs
    python -m sb3_core.zoo.sweep -f /shared/sweeps/gpu --grid grid.yml --gpus-per-run 1 --address auto  # a cluster

Each cell is one ``sb3_core.zoo.train`` run, with ``-f {folder}/{variant}/{EnvName}/seed{S}``, so its run folder
``.../{algo}/{EnvName}_{k}`` is an ordinary one (logs, checkpoints, ``evaluations.npz``) that ``evaluate``,
``plot``, ``video`` and ``-i`` read as any other. Each cell is a Ray task holding ``--cpus-per-run`` CPUs and
``--gpus-per-run`` GPUs; Ray places and runs them, and re-runs a task whose worker process died.

``--dry-run`` runs nothing and prints, per cell, its state, the step it reached, its newest evaluation, its measured
rate and the time left at that rate (:func:`~sb3_core.zoo.sweep_folder.cell_progress`), then its command: run it
while the sweep trains to see what each cell costs.

Restartable: a cell whose run reached its ``n_timesteps`` is skipped; any other cell with a checkpoint resumes
from the newest one (``-i RUN_FOLDER``, into the next numbered run folder, whose ``evaluations.npz`` continues the
old one), so a killed worker, a lost node or a stopped sweep loses at most the steps since the last checkpoint.
Rerunning the same command finishes the grid. A finished cell recorded in ``{folder}/recorded/results.csv`` (a
copy of the results folder of the same grid run elsewhere) counts as finished where its run folder is not here, so
a sweep continued on another machine (or a clean clone) reruns none of those cells, and ``sweep_results`` keeps
their rows.

Results (after the cells ran, or ``python -m sb3_core.zoo.sweep_results FOLDER``): ``{folder}/results.csv`` with a row
per (cell, evaluation), ``{folder}/summary.csv`` and ``summary.md`` with mean ± standard error across seeds per
(variant, env) at ``--summary-steps`` environment steps; ``python -m sb3_core.zoo.plot {folder}/results.csv`` draws it.

A grid file (``--grid``) names variants, each with its algorithm, config and extra hyperparameters::

    envs: [DCS/cartpole-swingup-clean-v0, DCS/cartpole-swingup-dynamic-medium-v0]
    seeds: [0, 1, 2]
    train_args: [--eval-episodes, "10"]          # optional, passed to every run
    order: envs                                  # optional: every variant of an env before the next env
    variants:
      coresac: {algo: coresac, conf: coresac-cpu}
      coresac-joint:                             # its own folder, so its cells never mix with coresac's
        algo: coresac
        conf: coresac-cpu
        params: {critic_model_update: joint}     # YAML values, passed as -params
        envs: [DCS/cartpole-swingup-dynamic-medium-v0]   # only these envs for this variant
        seeds: [0, 1]                                    # only these seeds for this variant
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import shlex
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_core.zoo.safe_files import UnsafeFileError, load_yaml_file, parse_key_values, parse_literal

# The cells and their state live in sweep_folder, shared with sweep_results and plot; re-exported here.
from sb3_core.zoo.sweep_folder import (  # noqa: F401
    ATTEMPTS_FILE,
    LOG_FILE,
    Cell,
    CellState,
    Variant,
    add_summary_steps_argument,
    attempts,
    cell_progress,
    cell_state,
)

PROG = "sb3_core.zoo.sweep"

#: In each cell folder: the torch threads its updates may use, written by :func:`share_idle_cores`.
UPDATE_THREADS_FILE = "update_threads"

#: Ray re-runs a cell whose worker died this many times by default (each re-run resumes from the checkpoint).
DEFAULT_MAX_RETRIES = 3

_GRID_KEYS = frozenset({"envs", "seeds", "variants", "train_args", "order", "final_episodes"})
_VARIANT_KEYS = frozenset({"algo", "conf", "params", "envs", "seeds"})
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


class SweepError(ValueError):
    """A mistake in the grid the user can fix (unknown algorithm, env ID, config, variant key): one line."""


# ---------------------------------------------------------------------------------------------------- commands
def train_argv(cell: Cell, train_args: Sequence[str], resume_from: Path | None = None) -> list[str]:
    """The ``sb3_core.zoo.train`` command line of a cell (without the program name).

    :param cell: the cell.
    :param train_args: extra options for every run (after the cell's own).
    :param resume_from: a run folder to resume from (``-i``).
    """
    argv = ["--algo", cell.variant.algo, "--env", cell.env_id, "--seed", str(cell.seed)]
    argv += ["-f", str(cell.log_folder)]
    if cell.variant.conf is not None:
        # Given on resume as well, so the run continues with the same config whatever -i's default is.
        argv += ["-conf", cell.variant.conf]
    if cell.variant.params:
        # sb3_core.zoo.train reads each -params value as a literal: repr() writes one that reads back the same.
        argv += ["-params", *(f"{key}:{value!r}" for key, value in cell.variant.params)]
    argv += list(train_args)
    if resume_from is not None:
        argv += ["-i", str(resume_from)]
    return argv


def with_threads(train_args: Sequence[str], cpus_per_run: float) -> list[str]:
    """``train_args`` plus ``--num-threads`` = the CPUs a run holds, unless they set it already."""
    train_args = list(train_args)
    if "--num-threads" not in train_args and cpus_per_run >= 1:
        # One torch thread per reserved CPU: more would compete with the other cells on the same machine.
        train_args += ["--num-threads", str(int(cpus_per_run))]
    return train_args


# ---------------------------------------------------------------------------------------------------- the Ray task
def share_idle_cores(cells: Sequence[Cell], total_cpus: int, cpus_per_run: int) -> dict[Cell, int]:
    """Give the cells still running the cores no queued cell waits for: write each one's update threads file.

    With as many cells as cores or more, each keeps ``cpus_per_run`` threads; with fewer (the end of a grid), the
    cores are shared out among them, the first cells taking what does not divide evenly.

    :param cells: the unfinished cells (running, or queued by Ray), in submission order.
    :param total_cpus: the CPUs of this machine's Ray instance.
    :param cpus_per_run: the CPUs each cell holds.
    :return: the threads written per cell.
    """
    shares: dict[Cell, int] = {}
    if not cells:
        return shares
    if len(cells) * cpus_per_run >= total_cpus:
        shares = dict.fromkeys(cells, cpus_per_run)
    else:
        each, extra = divmod(total_cpus, len(cells))
        shares = {cell: each + (i < extra) for i, cell in enumerate(cells)}
    for cell, threads in shares.items():
        path = cell.log_folder / UPDATE_THREADS_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(path.name + ".partial")
        partial.write_text(f"{threads}\n")
        os.replace(partial, path)  # a run never reads half a number
    return shares


def run_cell(
    cell: Cell, train_args: Sequence[str], share_threads: bool = False, final_episodes: int = 0
) -> dict[str, Any]:
    """Train one cell to its full step count, resuming from its newest checkpoint; skip it when finished.

    This is the body of each Ray task: Ray re-runs it when its worker process dies, and it then resumes. Training
    runs in this process (``sb3_core.zoo.train.main``), so killing the worker stops the training with it.

    :param cell: the cell.
    :param train_args: extra ``sb3_core.zoo.train`` options.
    :param share_threads: let the updates take the threads the sweep writes into the cell's
        :data:`UPDATE_THREADS_FILE` (:func:`share_idle_cores`).
    :param final_episodes: once finished, evaluate the final model on this many validation episodes
        (:mod:`sb3_core.zoo.final_evaluation`); 0: no final evaluation.
    :return: ``{"cell", "run_dir", "steps", "wall_s", "status"}``.
    :raises RuntimeError: the training run failed, or ended before its ``n_timesteps``.
    """
    from sb3_core.zoo.cli import pre_parse
    from sb3_core.zoo.final_evaluation import evaluate_final, needs_final_evaluation

    packages = pre_parse(list(train_args)).gym_packages  # the final evaluation needs the same env modules
    state = cell_state(cell)
    if state.finished is not None:
        status = "skipped"
        if needs_final_evaluation(cell, final_episodes):
            evaluate_final(cell, final_episodes, packages)
            status = "evaluated"
        return {
            "cell": cell.label,
            "run_dir": str(state.finished),
            "steps": state.steps,
            "wall_s": 0.0,
            "status": status,
        }
    argv = train_argv(cell, train_args, state.resume_from)
    if share_threads:
        argv += ["--update-threads-file", str(cell.log_folder / UPDATE_THREADS_FILE)]
    cell.log_folder.mkdir(parents=True, exist_ok=True)
    attempt = {
        "start": datetime.datetime.now().isoformat(timespec="seconds"),
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "resume_from": str(state.resume_from) if state.resume_from else None,
        "resume_step": state.steps,
        "argv": ["python", "-m", "sb3_core.zoo.train", *argv],
        **machine_record(cell),
    }
    _append_json(cell.log_folder / ATTEMPTS_FILE, attempt)
    start = time.monotonic()
    code = _train_logged(argv, cell.log_folder / LOG_FILE)
    wall = time.monotonic() - start
    after = cell_state(cell)
    status = "finished" if after.finished is not None else "failed"
    _append_json(
        cell.log_folder / ATTEMPTS_FILE,
        {"pid": os.getpid(), "status": status, "exit_code": code, "steps": after.steps, "wall_s": round(wall, 1)},
    )
    if after.finished is None:
        tail = _tail(cell.log_folder / LOG_FILE)
        raise RuntimeError(
            f"{cell.label}: training exited with code {code} at step {after.steps}; "
            f"log {cell.log_folder / LOG_FILE}:\n{tail}"
        )
    if needs_final_evaluation(cell, final_episodes):
        evaluate_final(cell, final_episodes, packages)
    return {
        "cell": cell.label,
        "run_dir": str(after.finished),
        "steps": after.steps,
        "wall_s": wall,
        "status": "finished",
    }


def machine_record(cell: Cell) -> dict[str, str]:
    """What an attempt ran on, for ``cells.csv``: the package's git commit (``-dirty`` with uncommitted changes to
    tracked files), torch's CPU capability, the precision the cell's algorithm trains in on this machine, and the
    machine's identity (:func:`machine_identity`).

    :param cell: the cell about to run.
    """
    import torch as th

    from sb3_core.precision import resolve_mixed_precision

    if cell.variant.algo == "coresac":
        # -params over the config's entry (coresac-cpu's door entries set "no") over the class default, "auto".
        choice = str(
            dict(cell.variant.params).get("mixed_precision", _config_entry(cell).get("mixed_precision", "auto"))
        )
        precision = {"no": "fp32", "bf16": "bf16"}[resolve_mixed_precision(choice, th.device("cpu"))[0]]
    else:
        precision = "fp32"  # the SAC baselines have no mixed-precision option
    return {
        "commit": source_commit(),
        "cpu_capability": str(th.backends.cpu.get_cpu_capability()),
        "precision": precision,
        "machine": machine_identity(),
    }


def _config_entry(cell: Cell) -> dict[str, Any]:
    """The cell's hyperparameter entry in its config (empty when the config has none for its env ID)."""
    from sb3_core.zoo.config_files import ConfigError
    from sb3_core.zoo.hyperparams import load_hyperparams

    try:
        return load_hyperparams(cell.env_id, cell.variant.algo, cell.variant.conf, check=False)
    except ConfigError:
        return {}


def machine_identity() -> str:
    """``HOSTNAME:BOOT`` with the first 8 characters of the kernel's boot id: one value per boot of one machine.

    The hostname alone is the same on every VM of a fleet; the boot id tells a resumed cell (same boot) from one
    restarted on a machine that came back empty (a new boot). ``HOSTNAME`` alone where the kernel has no boot id.
    """
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()[:8]
    except OSError:
        return socket.gethostname()
    return f"{socket.gethostname()}:{boot}"


def source_commit() -> str:
    """The git commit of the checkout ``sb3_core`` is imported from, ``""`` where it is not a git checkout."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return commit + ("-dirty" if dirty else "")


def _train_logged(argv: list[str], log: Path) -> int:
    """Run ``sb3_core.zoo.train.main(argv)`` with this process's stdout and stderr appended to ``log``."""
    from sb3_core.zoo import train

    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log, "ab", buffering=0) as f:
        f.write(
            f"\n===== {datetime.datetime.now().isoformat(timespec='seconds')} pid {os.getpid()}: "
            f"python -m sb3_core.zoo.train {' '.join(argv)}\n".encode()
        )
        # File-descriptor level, so output of C extensions and of rl_zoo3's prints lands in the cell's log too.
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            train.main(argv)
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except Exception:
            import traceback

            traceback.print_exc()
            code = 1
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
    return code


def _append_json(path: Path, record: dict[str, Any]) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


# ---------------------------------------------------------------------------------------------------- the grid
def load_grid(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check a grid file (see the module docstring).

    :raises SweepError: unreadable file, unknown key, or a malformed variant.
    """
    grid = load_yaml_file(path, "--grid", SweepError)  # as data, bounded: a grid on shared storage may be anyone's
    if not isinstance(grid, dict) or not isinstance(grid.get("variants"), dict) or not grid["variants"]:
        raise SweepError(f"--grid {path}: expected a mapping with a non-empty 'variants' mapping")
    unknown = set(grid) - _GRID_KEYS
    if unknown:
        raise SweepError(f"--grid {path}: unknown key(s) {sorted(unknown)}; known: {sorted(_GRID_KEYS)}")
    for name, spec in grid["variants"].items():
        if not isinstance(spec, dict) or "algo" not in spec:
            raise SweepError(f"--grid {path}: variant {name!r} needs at least 'algo'")
        unknown = set(spec) - _VARIANT_KEYS
        if unknown:
            raise SweepError(
                f"--grid {path}: variant {name!r}: unknown key(s) {sorted(unknown)}; known: {sorted(_VARIANT_KEYS)}"
            )
        if spec.get("params") is not None and not isinstance(spec["params"], dict):
            raise SweepError(f"--grid {path}: variant {name!r}: params must be a mapping of hyperparameters")
    return grid


def make_cells(
    folder: str | os.PathLike,
    variants: Sequence[Variant],
    envs: Sequence[str],
    seeds: Sequence[int],
    seeds_chosen: bool = False,
    order: str = "variants",
) -> list[Cell]:
    """Every cell of the grid, variant by variant, env by env, seed by seed (``order="envs"``: env by env, then
    variant by variant, so that every algorithm of a task runs before the next task).

    :param folder: the sweep folder.
    :param variants: the grid's rows.
    :param envs: the env IDs (a variant with its own ``envs`` uses those).
    :param seeds: the seeds (a variant with its own ``seeds`` uses those).
    :param seeds_chosen: ``seeds`` came from ``--seed``: a variant with its own seeds then runs those of them that
        are in ``seeds`` (``--seed 2`` never runs a seed the grid does not have for that variant).
    :param order: ``"variants"`` (default) or ``"envs"``: which comes first in the order the cells are submitted
        (Ray starts them in that order as CPUs free up).
    :raises SweepError: a variant without env IDs, duplicate variant names, no seeds, or an unknown order.
    """
    root = Path(folder).resolve()  # absolute: Ray workers do not share the driver's working directory
    names = [v.name for v in variants]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise SweepError(f"variant names must be distinct (they name the run folders): {duplicates}")
    if not seeds:
        raise SweepError("no seeds: give --seed S [S ...] or 'seeds' in the grid file")
    cells = []
    for variant in variants:
        if not _NAME.match(variant.name):
            raise SweepError(f"variant name {variant.name!r}: use letters, digits and _ . + - (it names a folder)")
        variant_envs = variant.envs if variant.envs is not None else tuple(envs)
        if not variant_envs:
            raise SweepError(f"variant {variant.name!r} has no env IDs: give --env ID [ID ...] or 'envs'")
        variant_seeds: Sequence[int] = seeds
        if variant.seeds is not None:
            variant_seeds = [s for s in variant.seeds if s in seeds] if seeds_chosen else variant.seeds
        cells += [Cell(variant, env_id, int(seed), root) for env_id in variant_envs for seed in variant_seeds]
    if order == "envs":
        # Stable: within an env the variants keep their order, and each variant its seeds.
        env_order = {env_id: i for i, env_id in enumerate(dict.fromkeys([*envs, *(c.env_id for c in cells)]))}
        cells.sort(key=lambda cell: env_order[cell.env_id])
    elif order != "variants":
        raise SweepError(f"order: {order!r}; accepted: 'variants' (default) or 'envs'")
    return cells


def check_cells(cells: Sequence[Cell], train_args: Sequence[str], grid_file: str | None = None) -> None:
    """Check every algorithm, env ID, config and ``-params`` value before any training starts, and every class a
    config or the params name (:mod:`sb3_core.zoo.named_classes`).

    :param grid_file: the ``--grid`` file the variants were read from, named in a message about their params.
    :raises SweepError: the first mistake found, naming the variant.
    """
    import gymnasium as gym

    try:
        import rl_zoo3
    except ImportError:
        message = "each cell is an sb3_core.zoo.train run, which needs rl_zoo3: pip install -e '.[zoo,sweep]'"
        raise SweepError(message) from None

    from sb3_core.zoo import cli
    from sb3_core.zoo.config_files import ConfigError, config_dir, read_config, resolve_conf_file
    from sb3_core.zoo.hyperparams import ALGORITHMS, algorithm_class, check_hyperparams
    from sb3_core.zoo.named_classes import NamedClassError, check_named_classes

    cli.register_algorithms()
    packages = cli.pre_parse(list(train_args)).gym_packages
    for module in packages:
        try:
            __import__(module)
        except ImportError as e:
            raise SweepError(f"--gym-packages {module}: {e}") from None
    import distracting_envs  # noqa: F401  (registers DCS/* and Robosuite/*)

    for variant in {cell.variant for cell in cells}:
        where = f"variant {variant.name!r}"
        if variant.algo not in rl_zoo3.ALGOS:
            raise SweepError(f"{where}: unknown algo {variant.algo!r}; known: {', '.join(sorted(rl_zoo3.ALGOS))}")
        for key, value in variant.params:
            try:
                parse_literal(repr(value))  # what sb3_core.zoo.train reads back from the -params word
            except UnsafeFileError:
                raise SweepError(f"{where}: params {key}: {value!r} cannot be passed as a -params value") from None
        conf = None
        if variant.conf is not None or (config_dir() / f"{variant.algo}.yml").is_file():
            try:
                # A grid is a file that may come from anyone, and rl_zoo3 runs a Python config (and importing a
                # dotted name's package runs it too): the sweep reads its configs as data only.
                conf = resolve_conf_file(variant.conf, variant.algo, yaml_only=True)
            except ConfigError as e:  # not YAML, or no such file or packaged config
                raise SweepError(f"{where}: {e}") from None
        entries = read_config(conf) if conf else None
        for env_id in sorted({cell.env_id for cell in cells if cell.variant == variant}):
            if env_id not in gym.registry:
                raise SweepError(
                    f"{where}: unknown env ID {env_id!r} (not registered; "
                    "`python -m distracting_envs list` prints this project's IDs)"
                )
            if entries is not None and env_id not in entries and "default" not in entries:
                raise SweepError(f"{where}: no entry for env ID {env_id!r} in {conf}")
            entry = entries.get(env_id, entries.get("default")) if entries is not None else None
            params_where = f"params of {where}" + (f" in {grid_file}" if grid_file else "") + " or -params"
            try:
                check_named_classes(
                    {**(entry if isinstance(entry, dict) else {}), **dict(variant.params)},
                    f"{env_id} in {conf}",
                    packages,
                    cli_keys=[key for key, _ in variant.params],
                    cli_where=params_where,
                )
            except NamedClassError as e:
                raise SweepError(f"{where}: {e}") from None
            if entries is not None and variant.algo in ALGORITHMS and isinstance(entries.get(env_id), dict):
                # The check sb3_core.zoo.train makes, before any cluster starts: a typo fails here, not in every cell.
                try:
                    check_hyperparams(
                        {**entries[env_id], **dict(variant.params)},
                        algorithm_class(variant.algo),
                        f"{env_id} in {conf}",
                        cli_keys=[key for key, _ in variant.params],
                    )
                except ConfigError as e:
                    raise SweepError(f"{where}: {e}") from None


# ---------------------------------------------------------------------------------------------------- driver
def run_sweep(
    cells: Sequence[Cell],
    train_args: Sequence[str] = (),
    cpus_per_run: float = 1,
    gpus_per_run: float = 0,
    address: str | None = None,
    num_cpus: int | None = None,
    max_retries: int = DEFAULT_MAX_RETRIES,
    final_episodes: int = 0,
) -> list[dict[str, Any]]:
    """Run every unfinished cell as a Ray task and wait for all of them.

    :param cells: the grid.
    :param train_args: extra ``sb3_core.zoo.train`` options for every run.
    :param cpus_per_run: CPUs each task holds (also the run's ``--num-threads`` unless ``train_args`` set it).
    :param gpus_per_run: GPUs each task holds.
    :param address: an existing Ray cluster (``auto``, ``ray://host:10001``, ``host:6379``); ``None`` starts a local
        one on this machine.
    :param num_cpus: CPUs of the local cluster (default: the machine's cores); ignored with ``address``.
    :param max_retries: times Ray re-runs a cell whose worker process died.
    :param final_episodes: evaluate each finished cell's final model on this many validation episodes (also a
        cell finished before, once); 0: none.
    :return: one result per cell (see :func:`run_cell`), failed cells with ``status: failed`` and the ``error``.
    """
    from sb3_core.zoo.final_evaluation import needs_final_evaluation

    results: list[dict[str, Any]] = []
    todo = []
    for cell in cells:
        state = cell_state(cell)
        if state.finished is not None and not needs_final_evaluation(cell, final_episodes):
            print(f"{PROG}: {cell.label}: finished ({state.steps} steps in {state.finished}), skipped")
            results.append(
                {
                    "cell": cell.label,
                    "run_dir": str(state.finished),
                    "steps": state.steps,
                    "wall_s": 0.0,
                    "status": "skipped",
                }
            )
        else:
            todo.append(cell)
    if not todo:
        return results
    # On this machine's own Ray instance, the cores that finished cells free go to the running ones; not on a
    # cluster (its CPUs are on other machines) nor when the user chose the threads.
    share_threads = address is None and "--num-threads" not in train_args and cpus_per_run >= 1
    train_args = with_threads(train_args, cpus_per_run)
    try:
        import ray
    except ImportError:
        raise SweepError("the sweep runs its cells on Ray: pip install -e '.[zoo,sweep]'") from None

    if address is not None:
        ray.init(address=address)
    else:
        ray.init(num_cpus=num_cpus)
    try:
        resources = ray.cluster_resources()
        if cpus_per_run > resources.get("CPU", 0) or gpus_per_run > resources.get("GPU", 0):
            raise SweepError(
                f"each run asks for {cpus_per_run} CPU(s) and {gpus_per_run} GPU(s), but the cluster "
                f"has {resources.get('CPU', 0)} CPU(s) and {resources.get('GPU', 0)} GPU(s)"
            )
        task = ray.remote(
            num_cpus=cpus_per_run,
            num_gpus=gpus_per_run,
            max_retries=max_retries,  # a dead worker process (SIGKILL, OOM, lost node): run again, resuming
            retry_exceptions=False,  # a failed run (bad config, crash in training) would fail again
            max_calls=1,  # a fresh process per cell: nothing of one run's global state leaks into the next
        )(run_cell)
        total_cpus = int(resources.get("CPU", 0))
        if share_threads:
            share_idle_cores(todo, total_cpus, int(cpus_per_run))
        pending = {task.remote(cell, train_args, share_threads, final_episodes): cell for cell in todo}
        for cell in todo:
            state = cell_state(cell)
            if state.finished is not None:
                how = f"finished at step {state.steps}, for its final evaluation only"
            elif state.resume_from:
                how = f"resuming from step {state.steps} ({state.resume_from})"
            else:
                how = "new"
            print(f"{PROG}: {cell.label}: submitted, {how}")
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            cell = pending.pop(done[0])
            try:
                result = ray.get(done[0])
                print(
                    f"{PROG}: {cell.label}: {result['status']} at {result['steps']} steps "
                    f"in {result['wall_s']:.0f} s ({len(results) + 1}/{len(cells)})"
                )
            except Exception as e:  # RayTaskError (the run failed) or WorkerCrashedError (retries used up)
                message = str(getattr(e, "cause", None) or e)
                print(f"{PROG}: {cell.label}: FAILED: {message}", file=sys.stderr)
                result = {
                    "cell": cell.label,
                    "run_dir": None,
                    "steps": cell_state(cell).steps,
                    "wall_s": 0.0,
                    "status": "failed",
                    "error": message,
                }
            results.append(result)
            if share_threads:
                for running, threads in share_idle_cores(list(pending.values()), total_cpus, int(cpus_per_run)).items():
                    if threads > cpus_per_run:
                        print(f"{PROG}: {running.label}: its updates now take {threads} threads (idle cores)")
    finally:
        ray.shutdown()
    return results


def _variants_from_args(args: argparse.Namespace, grid: dict[str, Any] | None) -> list[Variant]:
    if grid is not None and args.algo:
        raise SweepError("give either --algo or --grid (the grid file names its variants)")
    if args.variant and grid is None:
        raise SweepError("--variant selects variants of a --grid file")
    if grid is not None and args.conf:
        raise SweepError("give either -conf or --grid (the grid file names each variant's conf)")
    # -params applies to every cell, a grid's too; a key the variant also sets takes the command line's value, as
    # rl_zoo3's -params does over its config file.
    params = dict(_read_params(args.params or []))
    if grid is not None:
        unknown = sorted(set(args.variant or ()) - set(map(str, grid["variants"])))
        if unknown:
            known = ", ".join(map(str, grid["variants"]))
            raise SweepError(f"--variant {' '.join(unknown)}: not in the grid ({known})")
        return [
            Variant(
                name=str(name),
                algo=str(spec["algo"]),
                conf=None if spec.get("conf") is None else str(spec["conf"]),
                params=tuple({**(spec.get("params") or {}), **params}.items()),
                envs=None if spec.get("envs") is None else tuple(spec["envs"]),
                seeds=None if spec.get("seeds") is None else tuple(int(seed) for seed in spec["seeds"]),
            )
            for name, spec in grid["variants"].items()
            if not args.variant or str(name) in args.variant
        ]
    if not args.algo:
        raise SweepError("give --algo ALGO [ALGO ...] or --grid FILE")
    confs = _conf_by_algo(args.conf or [], args.algo)
    return [Variant(name=algo, algo=algo, conf=confs.get(algo), params=tuple(params.items())) for algo in args.algo]


def _conf_by_algo(items: list[str], algos: list[str]) -> dict[str, str]:
    """``-conf NAME`` (one algorithm) or ``-conf ALGO=NAME ...``."""
    if len(items) == 1 and "=" not in items[0]:
        if len(algos) > 1:
            raise SweepError(f"-conf {items[0]} for {len(algos)} algorithms: give -conf ALGO=CONF for each")
        return {algos[0]: items[0]}
    confs = {}
    for item in items:
        algo, sep, conf = item.partition("=")
        if not sep or algo not in algos:
            raise SweepError(f"-conf {item}: expected ALGO=CONF with ALGO one of {algos}")
        confs[algo] = conf
    return confs


def _read_params(items: list[str]) -> list[tuple[str, Any]]:
    """``key:value`` words, each value a literal read as data (:func:`~sb3_core.zoo.safe_files.parse_literal`)."""
    try:
        return list(parse_key_values(items).items())
    except UnsafeFileError as e:
        raise SweepError(str(e)) from None


def build_parser() -> argparse.ArgumentParser:
    """The command line (everything after ``--`` goes to every ``sb3_core.zoo.train`` run)."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=__doc__.splitlines()[0],
        epilog="Options after -- are passed to every sb3_core.zoo.train run, e.g. -- --eval-episodes 10 -P.",
    )
    parser.add_argument("-f", "--folder", required=True, help="sweep folder (shared storage on a multi-node cluster)")
    parser.add_argument("--algo", nargs="+", default=None, help="algorithms, one variant each")
    parser.add_argument("--env", nargs="+", default=None, help="env IDs")
    parser.add_argument("--seed", nargs="+", type=int, default=None, help="seeds (default: 0, or the grid's)")
    parser.add_argument(
        "-conf",
        "--conf-file",
        dest="conf",
        nargs="+",
        default=None,
        help="config for one algorithm (packaged name or path), or ALGO=CONF per algorithm",
    )
    parser.add_argument(
        "-params",
        "--hyperparams",
        dest="params",
        nargs="+",
        default=None,
        help="extra hyperparameters for every cell, key:value as in sb3_core.zoo.train (with --grid: "
        "added to each variant's params, over the same key)",
    )
    parser.add_argument("--grid", default=None, help="grid YAML file: variants (algo, conf, params, envs), envs, seeds")
    parser.add_argument("--variant", nargs="+", default=None, help="run only these variants of the grid file")
    parser.add_argument("--cpus-per-run", type=float, default=1, help="CPUs each run holds (default 1)")
    parser.add_argument("--gpus-per-run", type=float, default=0, help="GPUs each run holds (default 0)")
    parser.add_argument(
        "--address",
        default=None,
        help="an existing Ray cluster: auto, HOST:6379 or ray://HOST:10001 (default: start one here)",
    )
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray cluster (default: all)")
    parser.add_argument(
        "--max-retries",
        type=int,
        default=DEFAULT_MAX_RETRIES,
        help=f"re-runs of a cell whose worker died (default {DEFAULT_MAX_RETRIES})",
    )
    parser.add_argument(
        "--final-episodes",
        type=int,
        default=None,
        help="evaluate each finished cell's final model on N validation episodes (default: the grid's "
        "final_episodes, else none)",
    )
    add_summary_steps_argument(parser)
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="print each cell's state, progress (step, last evaluation, measured rate, time left) "
        "and command; run nothing",
    )
    return parser


def run(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Run the sweep the command line describes, then write its results files.

    :return: one result per cell (see :func:`run_sweep`).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    train_args: list[str] = []
    if "--" in argv:
        split = argv.index("--")
        argv, train_args = argv[:split], argv[split + 1 :]
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        grid = load_grid(args.grid) if args.grid else None
        variants = _variants_from_args(args, grid)
        envs = args.env if args.env is not None else (grid or {}).get("envs") or []
        seeds = args.seed if args.seed is not None else (grid or {}).get("seeds", [0])
        train_args = [str(a) for a in (grid or {}).get("train_args") or []] + train_args
        cells = make_cells(
            args.folder,
            variants,
            envs,
            seeds,
            seeds_chosen=args.seed is not None,
            order=str((grid or {}).get("order", "variants")),
        )
        check_cells(cells, train_args, args.grid)
    except SweepError as e:
        parser.exit(2, f"{PROG}: error: {e}\n")
    if args.dry_run:
        counts = {"finished": 0, "resume": 0, "new": 0}
        for cell in cells:
            state = cell_state(cell)
            what = "finished" if state.finished else f"resume from step {state.steps}" if state.resume_from else "new"
            counts[what.split()[0]] += 1
            argv = train_argv(cell, with_threads(train_args, args.cpus_per_run), state.resume_from)
            # What the cell has cost so far and will cost, read while it runs (its files are flushed as it goes).
            print(f"{cell.label}: {what}; {cell_progress(cell).describe()}")
            # Quoted for a shell: -params values such as critic_model_update:'joint' keep their quotes.
            print(f"    {shlex.join(['python', '-m', 'sb3_core.zoo.train', *argv])}")
        # The grid at a glance, after a list that can be a hundred lines long.
        print(
            f"{PROG}: {len(cells)} cells: {counts['finished']} finished, {counts['resume'] + counts['new']} to run "
            f"({counts['resume']} to resume, {counts['new']} new)"
        )
        return []
    try:
        final_episodes = (
            args.final_episodes if args.final_episodes is not None else int((grid or {}).get("final_episodes", 0))
        )
        results = run_sweep(
            cells,
            train_args,
            args.cpus_per_run,
            args.gpus_per_run,
            args.address,
            args.num_cpus,
            args.max_retries,
            final_episodes,
        )
    except SweepError as e:
        parser.exit(2, f"{PROG}: error: {e}\n")
    from sb3_core.zoo import sweep_results

    written = sweep_results.write_results(args.folder, args.summary_steps)
    print(f"{PROG}: wrote {', '.join(str(p) for p in written)}")
    failed = [r for r in results if r["status"] == "failed"]
    if failed:
        print(
            f"{PROG}: {len(failed)} of {len(results)} cells failed (their train.log says why); the same command "
            "retries them and skips the finished ones",
            file=sys.stderr,
        )
        raise SystemExit(1)
    return results


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-sweep``)."""
    try:
        run(argv)
    except KeyboardInterrupt:
        # Ray stops the cells with the driver; each resumes from its newest checkpoint on the next run.
        print(
            f"\n{PROG}: interrupted: the running cells stopped; the same command finishes the grid (finished cells "
            "are skipped, the others resume from their newest checkpoint)",
            file=sys.stderr,
        )
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
