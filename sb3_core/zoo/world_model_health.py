"""World-model health of a CoReSAC run: its contrastive loss against chance level, from the run's ``progress.csv``.

The contrastive loss of encodings that carry no information is ``ln(N)`` for ``N`` candidates
(:func:`sb3_core.losses.contrastive_chance_level`, logged as ``train/contrastive_chance``). A run whose loss sits
there has a world model that has learnt nothing yet; :func:`contrastive_health` says where it was at a few
environment steps and when it first fell below ``0.9 * ln(N)``. ``sb3_core.zoo.sweep_results`` writes these into
``cells.csv``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from sb3_core.zoo import protocol, runs
from sb3_core.zoo.sweep_folder import progress_rows

#: Environment steps at which a cell's contrastive loss is recorded.
HEALTH_ENV_STEPS = (10_000, 20_000, 50_000)
#: A world model has left chance once its contrastive loss falls below this share of ``ln(N)``.
CHANCE_SHARE = 0.9
#: Columns :func:`contrastive_health` fills (``""`` where a run has no such value).
HEALTH_COLUMNS = (
    "contrastive_chance",
    *(f"contrastive_{steps // 1000}k" for steps in HEALTH_ENV_STEPS),
    "below_0.9_chance_env_steps",
)


def _chance_from_config(config: dict) -> float | None:
    """ln(N) from a run's config, for runs logged before ``train/contrastive_chance`` existed."""
    from sb3_core.losses import contrastive_chance_level

    if "batch_size" not in config or "sequence_length" not in config:
        return None
    same = config.get("contrastive_negatives") == "same_sequence"
    return contrastive_chance_level(int(config["batch_size"]), int(config["sequence_length"]) - 1, same)


def contrastive_curve(run_dirs: Sequence[Path], env_id: str) -> tuple[list[tuple[int, float]], float | None]:
    """The contrastive loss by environment step over a run's folders (a resumed run continues in a new one).

    :param run_dirs: the run folders of one cell, oldest first.
    :param env_id: the env ID (for the action repeat).
    :return: ``(env_steps, loss)`` pairs sorted by step, and ``ln(N)`` (``None`` if neither logged nor in the config).
    """
    curve: dict[int, float] = {}
    chance = None
    for run in map(Path, run_dirs):
        if not (run / runs.PROGRESS_FILE).is_file():
            continue
        settings = runs.run_settings(run)
        repeat = protocol.action_repeat(env_id, settings.get("env_kwargs"))
        for row in progress_rows(run):
            if row.get("train/contrastive_loss"):
                curve[int(float(row["time/total_timesteps"])) * repeat] = float(row["train/contrastive_loss"])
                if row.get("train/contrastive_chance"):
                    chance = float(row["train/contrastive_chance"])
        if chance is None:
            chance = _chance_from_config(dict(settings.get("config") or {}))
    return sorted(curve.items()), chance


def contrastive_health(run_dirs: Sequence[Path], env_id: str) -> dict[str, str]:
    """:data:`HEALTH_COLUMNS` of one cell: ln(N), the loss at each of :data:`HEALTH_ENV_STEPS` (the first row logged
    at or after it: training rows come at episode ends) and the first step below ``0.9 * ln(N)``.

    :param run_dirs: the cell's run folders, oldest first.
    :param env_id: the env ID.
    :return: column -> text; ``""`` where there is no value (no contrastive loss, or the run stopped before).
    """
    curve, chance = contrastive_curve(run_dirs, env_id)
    health = dict.fromkeys(HEALTH_COLUMNS, "")
    if not curve:
        return health
    for steps, column in zip(HEALTH_ENV_STEPS, HEALTH_COLUMNS[1:-1]):
        at_or_after = [loss for step, loss in curve if step >= steps]
        health[column] = f"{at_or_after[0]:.3f}" if at_or_after else ""
    if chance is not None and math.isfinite(chance):
        health["contrastive_chance"] = f"{chance:.3f}"
        below = [step for step, loss in curve if loss < CHANCE_SHARE * chance]
        health["below_0.9_chance_env_steps"] = str(below[0]) if below else f"not by {curve[-1][0]}"
    return health
