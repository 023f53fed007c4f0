"""What "learning nothing" scores on each task: the uniform-random and the best-constant-action returns.

Each ``--env`` ID is made as the CPU config's evaluation env (``coresac-cpu``'s ``eval_env_kwargs``: for DCS 64x64
frames, fast rendering, the validation video split; for the door its 128 px render and crop box), as every
evaluation of the grids is, and played by policies that ignore what they see:

* ``random``: an action drawn uniformly from the action box at every step, ``-n`` episodes;
* ``constant v``: the same action ``v`` on every dimension at every step, for ``v`` in ``--constants`` (default
  -1 to 1 in steps of 0.25), ``--probe-episodes`` episodes each; the best of them (by mean return) is played
  until it too has ``-n`` episodes, and that figure is the floor. (Choosing the best on a few episodes favours
  a lucky constant a little; the rerun on fresh episodes corrects most of it.)

    python -m sb3_core.zoo.checks.floors -o benchmarks/results/cpu_six_tasks/floor_episodes.csv \
        --summary benchmarks/results/cpu_six_tasks/floors.csv

    python -m sb3_core.zoo.checks.floors --env Robosuite/door-panda-color-lighting-v0 -n 10 --probe-episodes 2 \
        -o benchmarks/results/cpu_door/floor_episodes.csv --summary benchmarks/results/cpu_door/floors.csv

Episodes already in ``-o`` are not played again, so an interrupted run continues. ``--summary`` writes one row per
(env, floor): the mean return over its episodes, its standard error, and where the env reports success (the door's
``info["is_success"]`` at the episode's last step, what SB3's evaluation counts) the share of episodes that ended in
success; empty for the DCS tasks, which have none.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

import distracting_envs  # noqa: F401  (registers the DCS/... IDs)
from sb3_core.zoo import evaluate
from sb3_core.zoo.checks.appended_csv import appended_rows
from sb3_core.zoo.hyperparams import load_hyperparams, split_hyperparams
from sb3_core.zoo.seed_statistics import mean_stderr_floats

#: The six tasks of the paper's table, under dynamic-medium distractions.
SIX_TASKS = tuple(
    f"DCS/{task}-dynamic-medium-v0"
    for task in ("ball_in_cup-catch", "cartpole-swingup", "cheetah-run", "finger-spin", "reacher-easy", "walker-walk")
)
COLUMNS = ("env", "policy", "episode", "return", "steps", "success")
SUMMARY_COLUMNS = ("env", "floor", "policy", "n_episodes", "mean", "stderr", "success_rate")


def play(env, policy: str, seed: int) -> tuple[float, int, bool | None]:
    """One episode of ``policy`` (``random`` or ``constant v``) on a one-env VecEnv reset with ``seed``; the random
    actions come from a generator of the same seed, so every episode is reproducible on its own.

    :return: the return, the steps, and whether the episode ended in success (the last step's
        ``info["is_success"]``), ``None`` where the env reports no success.
    """
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(seed)
    env.seed(seed)
    env.reset()
    total, steps, done, success = 0.0, 0, False, None
    while not done:
        if policy == "random":
            action = rng.uniform(low, high)[None].astype(np.float32)
        else:
            action = np.full((1, *low.shape), float(policy.split()[1]), dtype=np.float32)
        _, reward, dones, infos = env.step(action)
        total, steps, done = total + float(reward[0]), steps + 1, bool(dones[0])
    if "is_success" in infos[0]:
        success = bool(infos[0]["is_success"])
    return total, steps, success


def summarize(rows: list[dict[str, str]]) -> list[dict[str, object]]:
    """Per env: the random floor and the best constant's, from the episodes recorded."""
    out: list[dict[str, object]] = []
    for env_id in sorted({row["env"] for row in rows}):
        returns: dict[str, list[float]] = {}
        successes: dict[str, list[float]] = {}
        for row in rows:
            if row["env"] == env_id:
                returns.setdefault(row["policy"], []).append(float(row["return"]))
                if row.get("success"):  # empty where the env reports no success
                    successes.setdefault(row["policy"], []).append(float(row["success"] == "True"))
        constants = {p: r for p, r in returns.items() if p.startswith("constant")}
        floors = [("uniform random", "random")]
        if constants:
            floors.append(("best constant", max(constants, key=lambda p: (len(constants[p]), np.mean(constants[p])))))
        for floor, policy in floors:
            if policy not in returns:
                continue
            mean, stderr = mean_stderr_floats(returns[policy])
            out.append(
                {
                    "env": env_id,
                    "floor": floor,
                    "policy": policy,
                    "n_episodes": len(returns[policy]),
                    "mean": round(mean, 1),
                    "stderr": round(stderr, 1),
                    "success_rate": f"{np.mean(successes[policy]):.3f}" if policy in successes else "",
                }
            )
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", nargs="+", default=list(SIX_TASKS), help="IDs (default: the six dynamic-medium)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="CSV of episodes to append to")
    parser.add_argument("--summary", type=Path, default=None, help="CSV of floors to write")
    parser.add_argument("-n", "--n-episodes", type=int, default=20, help="episodes of each floor (default 20)")
    parser.add_argument("--probe-episodes", type=int, default=5, help="episodes per constant (default 5)")
    parser.add_argument("--constants", type=float, nargs="+", default=list(np.linspace(-1.0, 1.0, 9)))
    parser.add_argument("--seed", type=int, default=100, help="seed of the first episode (default 100)")
    args = parser.parse_args(argv)
    if args.probe_episodes < 1 or args.n_episodes < args.probe_episodes:
        parser.error("need 1 <= --probe-episodes <= --n-episodes")

    with appended_rows(args.output, COLUMNS, ("env", "policy", "episode")) as (done, write):
        for env_id in args.env:
            _, run = split_hyperparams(load_hyperparams(env_id, "coresac", conf_file="coresac-cpu"))
            env = evaluate.make_env(env_id, run["eval_env_kwargs"], args.seed)

            def played(policy: str, count: int) -> None:
                for episode in range(count):
                    if (env_id, policy, str(episode)) in done:
                        continue
                    total, steps, success = play(env, policy, args.seed + episode)
                    write(
                        {
                            "env": env_id,
                            "policy": policy,
                            "episode": episode,
                            "return": f"{total:.3f}",
                            "steps": steps,
                            "success": "" if success is None else str(success),
                        }
                    )
                    done.add((env_id, policy, str(episode)))
                    print(f"{env_id} {policy} episode {episode}: {total:.1f}", flush=True)

            played("random", args.n_episodes)
            constants = [f"constant {value:+.2f}" for value in args.constants]
            for policy in constants:
                played(policy, args.probe_episodes)
            probe = _recorded(args.output, env_id, args.probe_episodes)
            best = max(constants, key=lambda p: np.mean(probe[p]))
            played(best, args.n_episodes)
            env.close()
    if args.summary is not None:
        with open(args.output, newline="") as f:
            rows = list(csv.DictReader(f))
        with open(args.summary, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS)
            writer.writeheader()
            writer.writerows(summarize(rows))
        print(f"wrote {args.summary}")


def _recorded(path: Path, env_id: str, probe_episodes: int) -> dict[str, list[float]]:
    """The first ``probe_episodes`` returns of each constant on ``env_id`` in the episodes file."""
    returns: dict[str, list[float]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["env"] == env_id and row["policy"].startswith("constant") and int(row["episode"]) < probe_episodes:
                returns.setdefault(row["policy"], []).append(float(row["return"]))
    return returns


if __name__ == "__main__":
    main()
