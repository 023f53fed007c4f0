"""World-model losses and evaluation return of a few runs, side by side, at chosen environment steps.

Each ``--run LABEL FOLDER`` is an ordinary run folder of ``sb3_core.zoo.train``; its ``progress.csv`` gives the
contrastive, reward and KL losses logged at each step and its ``evaluations.npz`` the mean return there. This is how
``benchmarks/results/cpu_table/critic_grads_check.csv`` was written (a grid run next to its rerun with
``critic_grads_into_model=False``, same seed; the whole command is in docs/results-first-cpu-table.md):

    python -m sb3_core.zoo.checks.loss_check -o critic_grads_check.csv --env-steps 10000 20000 30000 40000 50000 \
        --run "coresac (default: critic gradient into Theta)" GRID_RUN_FOLDER \
        --run "coresac, critic_grads_into_model=False" RERUN_FOLDER
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from sb3_core.zoo import protocol, runs
from sb3_core.zoo.plot import load_run

COLUMNS = ("run", "env", "seed", "env_steps", "contrastive_loss", "reward_loss", "kl_loss", "eval_return")
LOSSES = ("contrastive_loss", "reward_loss", "kl_loss")


def losses_at(folder: Path, env_id: str, env_steps: list[int]) -> dict[int, dict[str, float]]:
    """The losses of ``progress.csv`` at each of ``env_steps`` (the training rows, not the evaluation-only ones)."""
    repeat = protocol.action_repeat(env_id, runs.run_settings(folder).get("env_kwargs"))
    found: dict[int, dict[str, float]] = {}
    with open(folder / runs.PROGRESS_FILE, newline="") as f:
        for row in csv.DictReader(f):
            steps = int(row["time/total_timesteps"] or 0) * repeat
            if steps in env_steps and row.get("train/contrastive_loss"):
                found[steps] = {name: float(row[f"train/{name}"]) for name in LOSSES}
    return found


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--run",
        nargs=2,
        action="append",
        required=True,
        metavar=("LABEL", "FOLDER"),
        help="a label and a run folder; repeat for each run",
    )
    parser.add_argument("--env-steps", nargs="+", type=int, required=True, help="environment steps of the rows")
    parser.add_argument("-o", "--output", type=Path, required=True, help="CSV to write")
    args = parser.parse_args(argv)

    rows = []
    for label, folder in args.run:
        run = load_run(folder)
        returns = dict(zip(run.env_steps.tolist(), run.returns.mean(axis=1).tolist()))
        losses = losses_at(run.folder, run.env_id, args.env_steps)
        missing = [s for s in args.env_steps if s not in losses or s not in returns]
        if missing:
            parser.error(f"{folder}: no training log row or evaluation at environment steps {missing}")
        for steps in args.env_steps:
            rows.append(
                {
                    "run": label,
                    "env": run.env_id,
                    "seed": run.seed,
                    "env_steps": steps,
                    **{name: f"{value:.3f}" for name, value in losses[steps].items()},
                    "eval_return": f"{returns[steps]:.1f}",
                }
            )
    with open(args.output, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {len(rows)} rows to {args.output}")


if __name__ == "__main__":
    main()
