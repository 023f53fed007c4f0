"""Does a trained policy act on what it sees, or play one action whatever the frames show?

Each finished cell of a sweep on ``--env`` (its final model) acts deterministically, as in evaluation, for ``-n``
episodes seeded from ``--seed``, on the validation video split where the env has one. Per episode it records the
return and, for the first action dimension, the mean and standard deviation over the episode's steps, the share of
saturated steps (``|a| > 0.95``) and how often the action changes sign. A policy whose action hardly varies within
an episode is open loop: its return is what that constant action earns, and it cannot depend on the background.
``--constant-floor`` adds the floor such policies set: every constant action from -1 to 1 in steps of 0.1 (the
first action dimension; the env's only one on cartpole), as variant ``constant +0.3`` and so on, through the same
loop.

    python -m sb3_core.zoo.checks.action_check benchmarks/results/cpu_table/results.csv \
        --env DCS/cartpole-swingup-dynamic-medium-v0 -o benchmarks/results/cpu_table/action_check.csv

Rows already in ``-o`` are not measured again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import distracting_envs  # noqa: F401  (registers the DCS/... IDs)
from sb3_core.zoo import evaluate, protocol, runs, sweep_results
from sb3_core.zoo.checks import results_parser
from sb3_core.zoo.checks.appended_csv import appended_rows

COLUMNS = (
    "variant",
    "seed",
    "env",
    "split",
    "episode",
    "return",
    "action_mean",
    "action_std",
    "saturated",
    "sign_changes",
    "steps",
)
SATURATED = 0.95
CONSTANT_ACTIONS = np.round(np.linspace(-1.0, 1.0, 21), 1)


class ConstantPolicy:
    """Plays one action at every step, whatever it sees: the open-loop floor."""

    def __init__(self, value: float, action_shape: tuple[int, ...]) -> None:
        self.action = np.zeros(action_shape, dtype=np.float32)
        self.action[0] = value

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = False
    ) -> tuple[np.ndarray, None]:
        return np.tile(self.action, (len(observation), 1)), None


def episode_actions(model: Any, env: Any) -> tuple[np.ndarray, float]:
    """The first action dimension at every step of one deterministic episode, and its return."""
    obs = env.reset()
    state, start = None, np.ones(1, dtype=bool)
    actions, total = [], 0.0
    while True:
        action, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
        actions.append(float(action[0, 0]))
        obs, reward, done, _ = env.step(action)
        total += float(reward[0])
        start = done
        if done[0]:
            return np.asarray(actions), total


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True, help="check the cells trained on this ID")
    parser.add_argument("-o", "--output", type=Path, required=True, help="CSV to append to")
    parser.add_argument("-n", "--n-episodes", type=int, default=3, help="episodes per cell (default 3)")
    parser.add_argument("--seed", type=int, default=100, help="seed of the first episode (default 100)")
    parser.add_argument("--constant-floor", action="store_true", help="also measure every constant action")
    args = parser.parse_args(argv)
    if args.n_episodes < 1:
        parser.error(f"--n-episodes must be at least 1, got {args.n_episodes}")

    finished = sweep_results.finished_cells(args.results, args.sweep_folder)
    cells = {(variant, seed): rows[-1] for (variant, env, seed), rows in finished.items() if env == args.env}
    jobs: list[tuple[str, int | str, dict[str, object], float | None]] = [
        (variant, seed, row, None) for (variant, seed), row in sorted(cells.items())
    ]
    if args.constant_floor and cells:
        # Same env settings as the first cell's run; the action ignores what it sees.
        jobs += [(f"constant {value:+.1f}", "-", next(iter(cells.values())), value) for value in CONSTANT_ACTIONS]
    split = protocol.EVAL_SPLIT if runs.accepts_kwarg(args.env, "split") else None
    with appended_rows(args.output, COLUMNS, ("variant", "seed", "env")) as (done, write):
        for variant, seed, row, constant in jobs:
            if (variant, str(seed), args.env) in done:
                continue
            run_dir, algo = Path(str(row["run_dir"])), str(row["algo"])  # results.csv's text
            settings = runs.run_settings(run_dir)
            kwargs = dict(settings["env_kwargs"] or {})
            if split is not None:
                kwargs["split"] = split
            env = evaluate.make_env(args.env, kwargs, args.seed, settings["frame_stack"])
            if constant is None:
                model = runs.load_model(algo, run_dir / f"{runs.env_name(args.env)}.zip", "cpu")
            else:
                model = ConstantPolicy(constant, env.action_space.shape)
            for episode in range(args.n_episodes):
                actions, total = episode_actions(model, env)
                record = {
                    "variant": variant,
                    "seed": seed,
                    "env": args.env,
                    "split": split or "-",
                    "episode": episode,
                    "return": f"{total:.3f}",
                    "action_mean": f"{actions.mean():.4f}",
                    "action_std": f"{actions.std():.4f}",
                    "saturated": f"{np.mean(np.abs(actions) > SATURATED):.3f}",
                    "sign_changes": int(np.sum(np.diff(np.sign(actions)) != 0)),
                    "steps": len(actions),
                }
                write(record)
                print(
                    f"{variant} seed {seed} episode {episode}: return {total:.1f}, action mean "
                    f"{actions.mean():+.2f} std {actions.std():.3f}, {record['sign_changes']} sign changes"
                )
            env.close()


if __name__ == "__main__":
    main()
