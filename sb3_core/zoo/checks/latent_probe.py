"""Does a trained representation hold the task's state, on backgrounds it trained on and on held-out ones?

A linear probe: each finished cell of a sweep on ``--env`` (its final model) watches the same episodes, uniform
random actions with the same seeds for every model, and ridge regression from the model's features to the task's
state (``DistractingControlEnv.task_state``: for cartpole, cart x, cos and sin of the pole angle, and both
velocities) is fitted on training-split episodes. It is scored (R², per state feature) on new training-split
episodes and on the same episodes over validation-split backgrounds, so that the only difference between the two
scores is the videos. Features: CoReSAC's SAC input (posterior mean and GRU state, filtered along the episode as it
acts, on posterior samples seeded per episode); SAC's critic features (its NatureCNN on the stacked frames). A
CoReSAC of the same architecture with fresh weights is the untrained control.

    python -m sb3_core.zoo.checks.latent_probe benchmarks/results/cpu_table/results.csv \
        --env DCS/cartpole-swingup-dynamic-medium-v0 -o benchmarks/results/cpu_table/latent_probe.csv

Rows already in ``-o`` are not probed again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch as th

import distracting_envs  # noqa: F401  (registers the DCS/... IDs)
from sb3_core.zoo import evaluate, runs, sweep_results
from sb3_core.zoo.checks import results_parser
from sb3_core.zoo.checks.appended_csv import appended_rows

COLUMNS = ("variant", "seed", "env", "eval_split", "target", "r2", "n_fit", "n_test")
FIT_SEEDS = range(1000, 1008)
TEST_SEEDS = range(2000, 2004)
RIDGE_PENALTIES = (0.1, 1.0, 10.0, 100.0, 1000.0)


def features_fn(model: Any) -> Any:
    """A function ``(obs, episode_start, executed_action) -> features`` that keeps the model's recurrent state."""
    policy = model.policy
    filter_step = getattr(getattr(policy, "features_extractor", None), "filter_step", None)
    if filter_step is not None:  # CoReSAC: filter along the episode with the actions taken
        state: list[Any] = [None]

        def coresac(obs: np.ndarray, start: bool, previous_action: np.ndarray | None) -> np.ndarray:
            obs_tensor, _ = policy.obs_to_tensor(obs)
            if start:
                deter, stoch, prev = policy.initial_state(1)
            else:
                deter, stoch = state[0]
                prev = th.as_tensor(policy.scale_action(previous_action), dtype=th.float32).reshape(1, -1)
            starts = th.tensor([1.0 if start else 0.0])
            latent, state[0] = filter_step(obs_tensor, (deter, stoch, prev), starts, deterministic=True)
            return latent[0].numpy()

        return coresac

    def sac(obs: np.ndarray, start: bool, previous_action: np.ndarray | None) -> np.ndarray:
        obs_tensor, _ = policy.obs_to_tensor(obs)
        return policy.critic.extract_features(obs_tensor, policy.critic.features_extractor)[0].numpy()

    return sac


def collect(
    model: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    frame_stack: int | None,
    seeds: range,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Features and task states of every step of one episode per seed, uniform random actions seeded alike."""
    env = evaluate.make_env(env_id, env_kwargs, seeds[0], frame_stack)
    base = env.envs[0].unwrapped
    length = base.episode_length // base.action_repeat
    feats, states = [], []
    names: list[str] = []
    step_features = features_fn(model)
    with th.no_grad():
        for seed in seeds:
            env.seed(seed)
            # CoReSAC acts on posterior samples by default: seeding them too makes the two splits' runs differ only
            # in their videos (and a clean env's two runs identical).
            th.manual_seed(seed)
            obs = env.reset()
            actions = np.random.default_rng(seed).uniform(-1, 1, (length, *env.action_space.shape)).astype(np.float32)
            for t in range(length):
                feats.append(step_features(obs, t == 0, actions[t - 1] if t else None))
                task_state = base.task_state()
                names = [f"{key}[{i}]" for key, value in task_state.items() for i in range(len(value))]
                states.append(np.concatenate(list(task_state.values())))
                if t < length - 1:  # the last step would auto-reset the VecEnv
                    obs, _, _, _ = env.step(actions[t][None])
    env.close()
    return np.asarray(feats, dtype=np.float64), np.asarray(states), names


def ridge_fit(x: np.ndarray, y: np.ndarray) -> Any:
    """Ridge regression on standardised features, its penalty chosen by 4-fold cross-validation."""
    mean, std = x.mean(0), x.std(0) + 1e-8

    def solve(xs: np.ndarray, ys: np.ndarray, penalty: float) -> tuple[np.ndarray, np.ndarray]:
        z = (xs - mean) / std
        weights = np.linalg.solve(z.T @ z + penalty * np.eye(z.shape[1]), z.T @ (ys - ys.mean(0)))
        return weights, ys.mean(0)

    folds = np.array_split(np.arange(len(x)), 4)  # contiguous folds: whole episodes stay together

    def cv_error(penalty: float) -> float:
        error = 0.0
        for fold in folds:
            train = np.setdiff1d(np.arange(len(x)), fold)
            weights, bias = solve(x[train], y[train], penalty)
            error += float((((x[fold] - mean) / std @ weights + bias - y[fold]) ** 2).sum())
        return error

    weights, bias = solve(x, y, min(RIDGE_PENALTIES, key=cv_error))
    return lambda xs: (xs - mean) / std @ weights + bias


def r2_scores(predicted: np.ndarray, target: np.ndarray) -> np.ndarray:
    return 1.0 - ((predicted - target) ** 2).sum(0) / ((target - target.mean(0)) ** 2).sum(0)


def untrained_copy(model: Any, seed: int = 0) -> Any:
    """The same model with every layer re-initialised (the untrained control)."""
    th.manual_seed(seed)
    for module in model.policy.modules():
        if module is not model.policy and hasattr(module, "reset_parameters"):
            module.reset_parameters()
    return model


def main(argv: list[str] | None = None) -> None:
    parser = results_parser(__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True, help="probe the cells trained on this ID")
    parser.add_argument("-o", "--output", type=Path, required=True, help="CSV to append to")
    args = parser.parse_args(argv)
    th.set_num_threads(1)

    finished = sweep_results.finished_cells(args.results, args.sweep_folder)
    # The last evaluation of each finished cell carries its run folder.
    cells = {(variant, seed): rows[-1] for (variant, env, seed), rows in finished.items() if env == args.env}
    jobs = [(variant, seed, row, False) for (variant, seed), row in sorted(cells.items())]
    coresac = [row for (variant, seed), row in sorted(cells.items()) if row["algo"] == "coresac"]
    if coresac:
        jobs.append(("coresac-untrained", 0, coresac[0], True))

    with appended_rows(args.output, COLUMNS, ("variant", "seed", "env")) as (done, write):
        for variant, seed, row, reinit in jobs:
            if (variant, str(seed), args.env) in done:
                continue
            run_dir, algo = Path(str(row["run_dir"])), str(row["algo"])  # results.csv's text
            model = runs.load_model(algo, run_dir / f"{runs.env_name(args.env)}.zip", "cpu")
            if reinit:
                model = untrained_copy(model)
            settings = runs.run_settings(run_dir)
            kwargs = dict(settings["env_kwargs"] or {})
            x_fit, y_fit, names = collect(
                model, args.env, {**kwargs, "split": "train"}, settings["frame_stack"], FIT_SEEDS
            )
            probe = ridge_fit(x_fit, y_fit)
            for split in ("train", "validation"):
                x, y, _ = collect(model, args.env, {**kwargs, "split": split}, settings["frame_stack"], TEST_SEEDS)
                scores = r2_scores(probe(x), y)
                print(
                    f"{variant} seed {seed}, {split} backgrounds: R² "
                    + ", ".join(f"{n} {r:.2f}" for n, r in zip(names, scores))
                    + f"; mean {scores.mean():.2f}"
                )
                for name, score in [*zip(names, scores), ("mean", scores.mean())]:
                    write(
                        {
                            "variant": variant,
                            "seed": seed,
                            "env": args.env,
                            "eval_split": split,
                            "target": name,
                            "r2": f"{score:.4f}",
                            "n_fit": len(x_fit),
                            "n_test": len(x),
                        }
                    )


if __name__ == "__main__":
    main()
