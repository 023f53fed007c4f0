"""``sweep_results --compare A B``: variant A's mean minus variant B's, in standard errors of that gap."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_core.zoo import sweep_results, variant_gap

CLEAN, DYNAMIC = "DCS/cartpole-swingup-clean-v0", "DCS/cartpole-swingup-dynamic-medium-v0"


def _run(folder: Path, variant: str, env_id: str, seed: int, returns: list[float]) -> None:
    """A run folder with only what the results read: evaluations every 1250 agent steps (10K env steps)."""
    name = env_id.replace("/", "-")
    run = folder / variant / name / f"seed{seed}" / variant / f"{name}_1"
    (run / name).mkdir(parents=True)
    with open(run / name / "args.yml", "w") as f:
        yaml.safe_dump({"env": env_id, "algo": variant, "env_kwargs": {}}, f)
    steps = 1250 * np.arange(1, len(returns) + 1)
    results = np.array([[value, value] for value in returns])  # two episodes, both at the seed's mean
    np.savez(run / "evaluations.npz", timesteps=steps, results=results, ep_lengths=np.ones_like(results))


def _stderr(values: list[float]) -> float:
    return float(np.std(values, ddof=1) / math.sqrt(len(values)))


def test_gap_and_its_standard_error_at_each_summary_step(tmp_path):
    folder = tmp_path / "sweep"
    for seed, returns in enumerate([[100.0, 300.0], [140.0, 420.0], [120.0, 330.0]]):
        _run(folder, "coresac", DYNAMIC, seed, returns)
    for seed, returns in enumerate([[90.0, 150.0], [110.0, 170.0]]):
        _run(folder, "radsac", DYNAMIC, seed, returns)
    _run(folder, "coresac-clean", CLEAN, 0, [200.0, 700.0])

    paths = sweep_results.write_results(folder, steps=[10_000, 20_000], compare=("coresac", "radsac"))
    assert [p.name for p in paths[-2:]] == ["comparison.csv", "comparison.md"]
    with open(folder / "comparison.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["env"], r["env_steps"], r["n_seeds_a"], r["n_seeds_b"]) for r in rows] == [
        (DYNAMIC, "10000", "3", "2"),
        (DYNAMIC, "20000", "3", "2"),
    ]
    gap = np.mean([300.0, 420.0, 330.0]) - np.mean([150.0, 170.0])
    gap_stderr = math.sqrt(_stderr([300.0, 420.0, 330.0]) ** 2 + _stderr([150.0, 170.0]) ** 2)
    assert float(rows[1]["gap"]) == pytest.approx(gap, abs=1e-3)  # the CSV keeps 3 decimals
    assert float(rows[1]["gap_stderr"]) == pytest.approx(gap_stderr, abs=1e-3)
    assert float(rows[1]["gap_in_stderrs"]) == pytest.approx(gap / gap_stderr, abs=1e-3)
    lines = (folder / "comparison.md").read_text().splitlines()
    assert lines[0] == "| env | env steps | coresac | radsac | gap coresac − radsac | s.e. of the gap | gap / s.e. |"
    assert lines[3] == (
        f"| `{DYNAMIC}` | 20K | 350.0 ± 36.1 (3 seeds) | 160.0 ± 10.0 (2 seeds) | 190.0 | "
        f"{gap_stderr:.1f} | {gap / gap_stderr:.1f} |"
    )


def test_a_variant_with_one_seed_has_a_gap_but_no_standard_error(tmp_path):
    folder = tmp_path / "sweep"
    _run(folder, "coresac", DYNAMIC, 0, [300.0])
    _run(folder, "radsac", DYNAMIC, 0, [150.0])
    _run(folder, "radsac", DYNAMIC, 1, [170.0])
    sweep_results.write_results(folder, steps=[10_000], compare=("coresac", "radsac"))
    with open(folder / "comparison.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert (row["gap"], row["stderr_a"], row["gap_stderr"], row["gap_in_stderrs"]) == ("140.000", "", "", "")
    assert (
        (folder / "comparison.md")
        .read_text()
        .splitlines()[2]
        .endswith("| 300.0 (1 seed) | 160.0 ± 10.0 (2 seeds) | 140.0 | – | – |")
    )


@pytest.mark.parametrize(
    "compare, message",
    [
        (
            ("coresac", "sac"),
            "no variant 'sac' has evaluations at the summary steps; those that do: coresac, coresac-clean, radsac",
        ),
        (("radsac", "radsac"), "two different variants, got 'radsac' twice"),
        (("coresac", "coresac-clean"), f"coresac ({DYNAMIC}) and coresac-clean ({CLEAN}) share no environment"),
    ],
)
def test_a_bad_pair_is_one_error_line_and_writes_no_file(tmp_path, capsys, compare, message):
    folder = tmp_path / "sweep"
    _run(folder, "coresac", DYNAMIC, 0, [300.0])
    _run(folder, "radsac", DYNAMIC, 0, [150.0])
    _run(folder, "coresac-clean", CLEAN, 0, [700.0])
    with pytest.raises(ValueError, match="--compare"):
        variant_gap.variant_gaps(sweep_results.summarize(sweep_results.collect(folder), [10_000]), *compare)
    with pytest.raises(SystemExit) as exit_info:
        sweep_results.main([str(folder), "--summary-steps", "10000", "--compare", *compare])
    error = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in error and len(error.strip().splitlines()) == 1, error
    assert not list(folder.glob("*.csv")) and not list(folder.glob("*.md"))  # refused before any file was written
