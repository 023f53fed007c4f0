"""Held-out check of a finished sweep: each cell's final model on the training and the validation video split of the
env it was trained on, and on the other setting of the same task (a dynamic-distraction model on the clean env,
a clean model on dynamic-medium, zero-shot), with uniform random actions on the same envs as the floor.

    python -m sb3_core.zoo.checks.split_check benchmarks/results/cpu_table/results.csv \
        -o benchmarks/results/cpu_table/split_check.csv -n 5

It prints figures and appends one CSV row per (cell, evaluation env, split) to ``-o`` as each one finishes; rows
already in that file are not evaluated again, so an interrupted check continues where it stopped. Every evaluation
is ``sb3_core.zoo.evaluate`` (deterministic actions, the run's own env kwargs, the same seeds for every model).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import distracting_envs
from sb3_core.zoo import evaluate, runs, sweep_results
from sb3_core.zoo.checks import results_parser
from sb3_core.zoo.checks.appended_csv import appended_rows

COLUMNS = ("variant", "algo", "train_env", "seed", "eval_env", "split", "env_steps", "mean", "stderr", "n_episodes")


def other_setting(env_id: str) -> str | None:
    """The clean twin of a distracted DCS ID, or the dynamic-medium twin of a clean one (None for other IDs)."""
    match = re.fullmatch(r"DCS/(?P<task>[a-z_]+-[a-z_]+)-(?P<setting>.+)-v0", env_id)
    if match is None:
        return None
    twin = "dynamic-medium" if match["setting"] == "clean" else "clean"
    return f"DCS/{match['task']}-{twin}-v0"


def has_video_splits(env_id: str) -> bool:
    """Whether ``env_id`` shows background videos, the only distraction with train / validation splits."""
    return "background" in distracting_envs.env_info(env_id).kwargs.get("distractions", ())


def checks(env_id: str) -> list[tuple[str, str | None]]:
    """(evaluation env, split) pairs for a model trained on ``env_id``; split None: the env has none (a clean env
    would give the same number twice)."""
    pairs: list[tuple[str, str | None]] = []
    for eval_env in filter(None, (env_id, other_setting(env_id))):
        pairs += [(eval_env, "train"), (eval_env, "validation")] if has_video_splits(eval_env) else [(eval_env, None)]
    return pairs


class UniformRandomPolicy:
    """The reference floor: uniform random actions, through the same ``evaluate_policy`` loop as the models."""

    def __init__(self, action_space: gym.Space, seed: int) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = False
    ) -> tuple[np.ndarray, None]:
        return np.stack([self.action_space.sample() for _ in range(len(observation))]), None


def random_policy_record(env_id: str, env_kwargs: dict[str, Any], n_episodes: int, seed: int) -> dict[str, Any]:
    """Evaluate :class:`UniformRandomPolicy` on ``env_id``; ``env_steps`` is 0 (it never trained)."""
    probe_env = gym.spec(env_id).make(**env_kwargs)
    action_space = probe_env.action_space
    probe_env.close()
    summary = evaluate.evaluate(UniformRandomPolicy(action_space, seed), env_id, env_kwargs, n_episodes, seed)
    print(
        f"uniform random actions on {env_id} ({env_kwargs.get('split', '-')}): "
        f"{summary['mean']:.1f} ± {summary['stderr']:.1f}"
    )
    return {"env_steps": 0, **summary}


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, required=True, help="CSV to append to")
    parser.add_argument("-n", "--n-episodes", type=int, default=5)
    parser.add_argument("--random-episodes", type=int, default=20, help="episodes of the uniform-random floor")
    parser.add_argument("--seed", type=int, default=100, help="seed of every evaluation env")
    args = parser.parse_args(argv)

    measured_by = ("variant", "train_env", "seed", "eval_env", "split")
    with appended_rows(args.output, COLUMNS, measured_by) as (done, write):
        # The last evaluation of each finished cell carries its run folder.
        cells = {key: rows[-1] for key, rows in sweep_results.finished_cells(args.results, args.sweep_folder).items()}
        # One uniform-random row per (train env) and evaluation, with the env kwargs of that env's first cell.
        randoms = {(env_id, "random"): row for (_, env_id, _), row in sorted(cells.items(), reverse=True)}
        jobs = [(variant, env_id, seed, row) for (variant, env_id, seed), row in sorted(cells.items())]
        jobs += [("random", env_id, args.seed, row) for (env_id, _), row in sorted(randoms.items())]
        for variant, env_id, seed, row in jobs:
            run_dir, algo = Path(str(row["run_dir"])), str(row["algo"])  # results.csv's text
            model = run_dir / f"{runs.env_name(env_id)}.zip"
            # Random actions ignore the pixels: one evaluation on the train env's evaluation split is enough.
            floor = [(env_id, "validation" if has_video_splits(env_id) else None)]
            pairs = floor if variant == "random" else checks(env_id)
            for eval_env, split in pairs:
                key = (variant, env_id, str(seed), eval_env, split or "-")
                if key in done:
                    continue
                if variant == "random":
                    env_kwargs = dict(runs.run_settings(run_dir)["env_kwargs"] or {})
                    if split is not None:
                        env_kwargs["split"] = split
                    record = random_policy_record(eval_env, env_kwargs, args.random_episodes, args.seed)
                else:
                    argv_eval = [
                        "--algo",
                        algo,
                        "--env",
                        eval_env,
                        "--train-env",
                        env_id,
                        "--model",
                        str(model),
                        "-n",
                        str(args.n_episodes),
                        "--seed",
                        str(args.seed),
                        "--no-progress",
                    ]
                    if split is not None:
                        argv_eval += ["--split", split]
                    record = evaluate.run(argv_eval)
                write(
                    {
                        "variant": variant,
                        "algo": "-" if variant == "random" else algo,
                        "train_env": env_id,
                        "seed": seed,
                        "eval_env": eval_env,
                        "split": split or "-",
                        "env_steps": record["env_steps"],
                        "mean": f"{record['mean']:.3f}",
                        "stderr": f"{record['stderr']:.3f}",
                        "n_episodes": record["n_episodes"],
                    }
                )


if __name__ == "__main__":
    main()
