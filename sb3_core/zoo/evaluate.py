"""Evaluate a saved model on any registered ID and video split: mean ± standard error, then one JSON line.

    python -m sb3_core.zoo.evaluate --algo coresac --env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1
    python -m sb3_core.zoo.evaluate --algo coresac --env DCS/cheetah-run-dynamic-hard-v0 \\
        --train-env DCS/cheetah-run-dynamic-medium-v0 -f logs --exp-id 1 --split train -n 20
    python -m sb3_core.zoo.evaluate --algo sac --env DCS/cartpole-swingup-clean-v0 --model path/to/model.zip

The paper's protocol: deterministic actions, the validation split (held-out backgrounds; the default for every env
that has splits), 100 episodes per checkpoint, mean ± standard error. The env kwargs (image size, render size, ...)
are the ones the run was trained with, so the model sees the same observations; ``--env-kwargs`` overrides them.
``--seed S`` seeds the env and every RNG the model draws from (CoReSAC samples its posterior state even when acting
deterministically), so the same command gives the same returns. A progress bar on stderr shows the episodes done
and their running mean (``--no-progress`` turns it off); torch uses one thread by default (``--num-threads``),
which is fastest for acting one observation at a time.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from sb3_core.zoo import protocol
from sb3_core.zoo.cli import KeyValues, add_num_threads_argument, check_env_id, fail, set_num_threads
from sb3_core.zoo.config_files import ConfigError
from sb3_core.zoo.runs import accepts_kwarg, load_model, resolve_model, run_policy_kwargs, run_settings
from sb3_core.zoo.seed_statistics import mean_stderr_floats, sample_std

PROG = "sb3_core.zoo.evaluate"


def make_env(env_id: str, env_kwargs: dict[str, Any], seed: int, frame_stack: int | None = None) -> Any:
    """A one-env VecEnv wrapped like rl_zoo3's training env: Monitor, then ``frame_stack`` frames stacked on the
    channel axis (the run's ``frame_stack`` hyperparameter; None or 1: none), then channel-first images."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
    from stable_baselines3.common.vec_env import VecFrameStack, VecTransposeImage

    spec = gym.spec(env_id)
    env = make_vec_env(lambda **kw: spec.make(**kw), n_envs=1, seed=seed, env_kwargs=env_kwargs)
    if frame_stack is not None and frame_stack > 1:
        env = VecFrameStack(env, frame_stack)  # rl_zoo3's order: stack HWC frames, then transpose
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and is_image_space(space) and not is_image_space_channels_first(space):
        env = VecTransposeImage(env)
    return env


def evaluate(
    model: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    n_episodes: int = protocol.PAPER_EVAL_EPISODES,
    seed: int = 0,
    deterministic: bool = True,
    progress: bool = False,
    frame_stack: int | None = None,
) -> dict[str, Any]:
    """Run ``n_episodes`` episodes and summarise their returns.

    :param model: a loaded SB3 model (recurrent state is threaded by ``evaluate_policy``).
    :param env_id: the ID to evaluate on.
    :param env_kwargs: its constructor kwargs (including ``split``).
    :param n_episodes: number of episodes.
    :param seed: seed of the evaluation env, and of Python's, NumPy's and torch's global RNGs and the model's
        action space (CoReSAC samples its posterior state even for deterministic actions), so the same seed gives
        the same returns.
    :param deterministic: deterministic actions (the paper's protocol).
    :param progress: show a progress bar (stderr) of the episodes done and their running mean return.
    :param frame_stack: frames the model sees stacked (its run's ``frame_stack``; None: one).
    :return: ``mean``, ``stderr``, ``std``, ``n_episodes``, ``returns`` and ``lengths``.
    """
    from stable_baselines3.common.evaluation import evaluate_policy
    from tqdm import tqdm

    env = make_env(env_id, env_kwargs, seed, frame_stack)
    model.set_random_seed(seed)  # SB3's: random, NumPy, torch (and CUDA) and the action space
    # 100 episodes take many minutes on a CPU: report each finished episode (evaluate_policy calls back every step).
    bar = tqdm(total=n_episodes, desc="evaluate", unit="episode", disable=not progress, file=sys.stderr)
    finished: list[float] = []

    def show(episode_returns: list[float]) -> None:
        if len(episode_returns) > len(finished):
            finished.extend(float(r) for r in episode_returns[len(finished) :])
            bar.set_postfix_str(f"mean {np.mean(finished):.1f}, last {finished[-1]:.1f}", refresh=False)
            bar.update(len(finished) - bar.n)

    try:
        returns, lengths = evaluate_policy(
            model,
            env,
            n_eval_episodes=n_episodes,
            deterministic=deterministic,
            return_episode_rewards=True,
            callback=lambda local, _: show(local["episode_rewards"]),
        )
        # With return_episode_rewards, the per-episode lists (SB3 types the result as either form).
        assert isinstance(returns, list) and isinstance(lengths, list)
        show(returns)  # evaluate_policy records the last episode after its last callback
    finally:
        bar.close()
        env.close()
    mean, stderr = mean_stderr_floats(returns)
    return {
        "mean": mean,
        # One episode has no measured spread; the JSON line keeps a number there (0.0), as it always has.
        "stderr": stderr if len(returns) > 1 else 0.0,
        "std": sample_std(returns),
        "n_episodes": len(returns),
        "returns": [round(float(r), 4) for r in returns],
        "lengths": [int(n) for n in lengths],
    }


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="coresac", help="algorithm of the run (coresac, sac, ...)")
    parser.add_argument("--env", required=True, help="ID to evaluate on")
    parser.add_argument("--train-env", default=None, help="ID the run was trained on, if not --env")
    parser.add_argument("-f", "--folder", default="logs", help="log folder (as for train -f)")
    parser.add_argument("--exp-id", type=int, default=0, help="run number (0: newest)")
    parser.add_argument("--model", default=None, help="a model .zip (instead of -f/--exp-id)")
    parser.add_argument("--load-best", action="store_true", help="the run's best_model.zip")
    parser.add_argument("--load-checkpoint", type=int, default=None, help="the checkpoint at N agent steps")
    parser.add_argument(
        "--split", default=None, help=f"video split (default: {protocol.EVAL_SPLIT} when the env has splits)"
    )
    parser.add_argument("-n", "--n-episodes", type=int, default=protocol.PAPER_EVAL_EPISODES)
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the env and of every RNG the model draws from (same seed, same returns)",
    )
    parser.add_argument("--stochastic", action="store_true", help="sample actions (default: deterministic)")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--env-kwargs", type=str, nargs="+", action=KeyValues, help="override env kwargs (k:v)")
    parser.add_argument("--gym-packages", nargs="+", default=[], help="extra modules that register envs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_num_threads_argument(parser)
    return parser.parse_args(argv)


def run(argv: list[str] | None = None) -> dict[str, Any]:
    """Evaluate as the command line says; print and return the summary."""
    args = parse_args(argv)
    set_num_threads(args.num_threads)
    check_env_id(PROG, args.env, args.gym_packages)
    try:
        train_env = args.train_env or args.env
        run, model_path = resolve_model(args)
        settings = run_settings(run)
        env_kwargs = dict(settings["env_kwargs"] or {})
        env_kwargs.update(args.env_kwargs or {})
        has_split = accepts_kwarg(args.env, "split")
        if args.split is not None and not has_split:
            raise ConfigError(f"--split {args.split}: {args.env} has no video splits")
        if has_split:
            env_kwargs["split"] = args.split or protocol.EVAL_SPLIT
        model = load_model(args.algo, model_path, args.device, run_policy_kwargs(settings))
    except ConfigError as e:
        fail(PROG, str(e))
    summary = evaluate(
        model,
        args.env,
        env_kwargs,
        args.n_episodes,
        args.seed,
        deterministic=not args.stochastic,
        progress=not args.no_progress,
        frame_stack=settings["frame_stack"],
    )
    split = env_kwargs.get("split", "-")
    print(
        f"{args.env} ({split} split), {summary['n_episodes']} episodes: "
        f"{summary['mean']:.1f} ± {summary['stderr']:.1f} (mean ± s.e.; std {summary['std']:.1f})"
    )
    record = {
        "env_id": args.env,
        "train_env_id": train_env,
        "algo": args.algo,
        "model": str(model_path),
        "num_timesteps": int(model.num_timesteps),
        "env_steps": int(model.num_timesteps) * protocol.action_repeat(train_env, env_kwargs),
        "split": split,
        "deterministic": not args.stochastic,
        "seed": args.seed,
        **summary,
    }
    print(json.dumps(record))
    sys.stdout.flush()
    return record


def main(argv: list[str] | None = None) -> None:
    """Console entry point (``coresac-evaluate``)."""
    run(argv)


if __name__ == "__main__":
    main()
