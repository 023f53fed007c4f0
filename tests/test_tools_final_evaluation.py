"""A sweep's final evaluation: each finished cell's final model on N validation episodes, and the table of them."""

from __future__ import annotations

import csv
import json
import math
import zipfile
from pathlib import Path

import pytest
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import sweep_results, train
from sb3_core.zoo.final_evaluation import (
    FINAL_FILE,
    evaluate_final,
    final_table,
    needs_final_evaluation,
)
from sb3_core.zoo.sweep_folder import Cell, Variant
from test_zoo_toy_env import TOY_ID
from test_zoo_train import TINY_SAC


def test_a_finished_cell_is_evaluated_once_on_its_final_model(tmp_path):
    cell = Cell(Variant("sac", "sac"), TOY_ID, 1, tmp_path.resolve())
    conf = tmp_path / "conf.yml"
    conf.write_text(yaml.safe_dump({TOY_ID: {**TINY_SAC, "n_timesteps": 120}}))
    assert not needs_final_evaluation(cell, 3)  # not finished yet: nothing to evaluate
    # The cell's run, laid out as the sweep's (-f the cell folder).
    train.main(["--algo", "sac", "--env", TOY_ID, "-conf", str(conf), "-f", str(cell.log_folder), "--seed", "1"])
    assert needs_final_evaluation(cell, 3)
    record = evaluate_final(cell, 3)
    assert record["n_episodes"] == 3 and len(record["returns"]) == 3 and record["seed"] == 1
    assert record["split"] == "validation" and record["model"].endswith("ZooToy-pixel-target-v0.zip")
    assert json.loads((cell.log_folder / FINAL_FILE).read_text())["mean"] == pytest.approx(record["mean"])
    assert not needs_final_evaluation(cell, 3) and needs_final_evaluation(cell, 5)  # 5 episodes: evaluate again
    sweep_results.write_results(tmp_path)
    with open(tmp_path / "final.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["variant"], r["env"], r["seed"], r["n_episodes"]) for r in rows] == [("sac", TOY_ID, "1", "3")]
    # Relative to the sweep folder (shipped files hold no machine's path) and naming the model evaluated.
    assert not Path(rows[0]["model"]).is_absolute() and (tmp_path / rows[0]["model"]).resolve() == Path(record["model"])
    assert f"| sac | `{TOY_ID}` | {record['mean']:.1f} | 1 |" in (tmp_path / "final.md").read_text()
    # A model the evaluate tool refuses (its zip names a policy class from another module): a plain error naming
    # the cell, which a Ray worker reports instead of dying and being retried.
    model = Path(record["model"])
    with zipfile.ZipFile(model) as source:
        items = {item.filename: source.read(item.filename) for item in source.infolist()}
    data = json.loads(items["data"])
    data["policy_class"]["__module__"] = "os"
    items["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as target:
        for name, content in items.items():
            target.writestr(name, content)
    with pytest.raises(RuntimeError, match=r"seed 1: the final evaluation of .* failed \(sb3_core.zoo.evaluate exited"):
        evaluate_final(cell, 3)


def test_the_multi_env_mean_is_taken_per_seed_then_across_seeds():
    rows = [
        {"variant": "coresac", "env": env, "seed": seed, "mean": value}
        for env, seed, value in [("a", 0, 10.0), ("b", 0, 30.0), ("a", 1, 20.0), ("b", 1, 60.0), ("a", 2, 5.0)]
    ]
    table = {(t["variant"], t["env"]): t for t in final_table(rows)}
    assert table[("coresac", "a")]["mean"] == pytest.approx(35.0 / 3) and table[("coresac", "a")]["n_seeds"] == 3
    overall = table[("coresac", "mean over 2 envs")]
    # Seed 2 lacks env b: left out. Seeds 0 and 1: (10 + 30) / 2 = 20 and (20 + 60) / 2 = 40.
    assert overall["n_seeds"] == 2 and overall["mean"] == pytest.approx(30.0)
    assert overall["stderr"] == pytest.approx(math.sqrt(200.0) / math.sqrt(2))
