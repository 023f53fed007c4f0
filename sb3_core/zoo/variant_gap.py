"""The gap between two variants of a sweep in standard errors: does one beat the other by more than seed noise?

The CoRe paper reports each cell as mean ± standard error over seeds and calls a method better where the gap is
several of those errors (cartpole swingup, dynamic-medium: CoRe 354 ± 26 against SAC+RAD 192 ± 6)::

    python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_paper_budget_runs --summary-steps 500000 \\
        --compare coresac radsac

writes ``comparison.csv`` (``env, env_steps, variant_a, n_seeds_a, mean_a, stderr_a, variant_b, n_seeds_b, mean_b,
stderr_b, gap, gap_stderr, gap_in_stderrs``) and ``comparison.md`` beside ``summary.csv``: one row per environment
and summary step that both variants reached. ``gap`` is ``mean_a - mean_b``; the seeds of the two variants are
independent runs, so the gap's standard error is ``sqrt(stderr_a**2 + stderr_b**2)``, and ``gap_in_stderrs`` is
their ratio (blank where a variant has a single seed, whose standard error is unknown).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

from sb3_core.zoo.sweep_folder import seeds_mean_label, steps_label

COMPARISON_CSV, COMPARISON_MD = "comparison.csv", "comparison.md"


@dataclasses.dataclass(frozen=True)
class VariantGap:
    """Variant A's mean return minus variant B's, on one environment at one environment step."""

    env: str
    env_steps: int
    variant_a: str
    n_seeds_a: int
    mean_a: float
    stderr_a: float  # NaN with a single seed, as in the summary
    variant_b: str
    n_seeds_b: int
    mean_b: float
    stderr_b: float

    @property
    def gap(self) -> float:
        return self.mean_a - self.mean_b

    @property
    def gap_stderr(self) -> float:
        """Standard error of the gap: the two variants' seeds are independent, so their variances add."""
        return math.hypot(self.stderr_a, self.stderr_b)

    @property
    def gap_in_stderrs(self) -> float:
        return self.gap / self.gap_stderr if self.gap_stderr > 0 else math.nan


#: Columns of ``comparison.csv``.
COMPARISON_COLUMNS = (*(field.name for field in dataclasses.fields(VariantGap)), "gap", "gap_stderr", "gap_in_stderrs")


def variant_gaps(summary: Sequence, variant_a: str, variant_b: str) -> list[VariantGap]:
    """Pair the two variants' summary rows (same environment, same step).

    :param summary: :func:`sb3_core.zoo.sweep_results.summarize`'s rows (``variant, env, env_steps, n_seeds, mean,
        stderr``).
    :param variant_a: the variant whose mean comes first in the gap (e.g. ``coresac``).
    :param variant_b: the variant subtracted (e.g. ``radsac``).
    :return: one gap per (env, step) both variants hold, sorted by env and step.
    :raises ValueError: a name that is no variant of the summary, the same name twice, or two variants that share no
        environment.
    """
    variants = sorted({row.variant for row in summary})
    for name in (variant_a, variant_b):
        if name not in variants:
            raise ValueError(
                f"--compare: no variant {name!r} has evaluations at the summary steps; those that do: "
                f"{', '.join(variants) or 'none (no evaluations yet)'}"
            )
    if variant_a == variant_b:
        raise ValueError(f"--compare needs two different variants, got {variant_a!r} twice")
    rows_b = {(row.env, row.env_steps): row for row in summary if row.variant == variant_b}
    gaps = [
        VariantGap(a.env, a.env_steps, variant_a, a.n_seeds, a.mean, a.stderr, variant_b, b.n_seeds, b.mean, b.stderr)
        for a in summary
        if a.variant == variant_a and (b := rows_b.get((a.env, a.env_steps))) is not None
    ]
    if not gaps:
        envs_a = sorted({row.env for row in summary if row.variant == variant_a})
        envs_b = sorted({row.env for row in summary if row.variant == variant_b})
        raise ValueError(
            f"--compare: {variant_a} ({', '.join(envs_a)}) and {variant_b} ({', '.join(envs_b)}) share "
            "no environment and summary step; variants are compared on the same environment"
        )
    return sorted(gaps, key=lambda gap: (gap.env, gap.env_steps))


def comparison_markdown(gaps: Sequence[VariantGap]) -> str:
    """The gaps as a Markdown table, a row per (env, step)."""
    a, b = gaps[0].variant_a, gaps[0].variant_b
    lines = [
        f"| env | env steps | {a} | {b} | gap {a} − {b} | s.e. of the gap | gap / s.e. |",
        "|---|---|---|---|---|---|---|",
    ]
    for gap in gaps:
        z = "–" if math.isnan(gap.gap_in_stderrs) else f"{gap.gap_in_stderrs:.1f}"
        spread = "–" if math.isnan(gap.gap_stderr) else f"{gap.gap_stderr:.1f}"
        mean_a = seeds_mean_label(gap.mean_a, gap.stderr_a, gap.n_seeds_a)
        mean_b = seeds_mean_label(gap.mean_b, gap.stderr_b, gap.n_seeds_b)
        step = steps_label(gap.env_steps)
        lines.append(f"| `{gap.env}` | {step} | {mean_a} | {mean_b} | {gap.gap:.1f} | {spread} | {z} |")
    lines.append("\nThe gap's standard error is sqrt(s.e.² + s.e.²) of the two means (independent seeds).")
    return "\n".join(lines) + "\n"


def write_comparison(folder: str | Path, gaps: Sequence[VariantGap]) -> list[Path]:
    """Write ``comparison.csv`` and ``comparison.md`` into ``folder``.

    :param folder: the sweep folder.
    :param gaps: :func:`variant_gaps`'s rows (at least one).
    :return: the two paths.
    """
    folder = Path(folder)
    table = folder / COMPARISON_CSV
    with open(table, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(COMPARISON_COLUMNS)
        for gap in gaps:
            values = [*dataclasses.astuple(gap), gap.gap, gap.gap_stderr, gap.gap_in_stderrs]
            writer.writerow([_cell(value) for value in values])
    markdown = folder / COMPARISON_MD
    markdown.write_text(comparison_markdown(gaps))
    return [table, markdown]


def _cell(value: object) -> object:
    """A CSV cell: floats to 3 decimals, NaN (a single seed's unknown error) blank, the rest as they are."""
    if not isinstance(value, float):
        return value
    return "" if math.isnan(value) else f"{value:.3f}"
