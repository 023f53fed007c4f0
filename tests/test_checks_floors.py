"""The floors check: what a policy that ignores its observations scores, with the door's success rate."""

import csv

import pytest

import distracting_envs  # noqa: F401  (registers the IDs)
from sb3_core.zoo import evaluate
from sb3_core.zoo.checks import floors
from sb3_core.zoo.checks.appended_csv import appended_rows

CARTPOLE = "DCS/cartpole-swingup-dynamic-medium-v0"
DOOR = "Robosuite/door-panda-color-lighting-v0"


def test_play_on_the_real_door_reports_the_last_steps_success_and_dcs_reports_none():
    door = evaluate.make_env(DOOR, {"render_size": 32, "render_quality": "fast", "horizon": 5}, seed=0)
    total, steps, success = floors.play(door, "constant +0.50", seed=3)
    assert steps == 5 and success is False  # five steps cannot open the door
    assert total == pytest.approx(floors.play(door, "constant +0.50", seed=3)[0], abs=1e-9)  # seeded: reproducible
    door.close()
    cartpole = evaluate.make_env(CARTPOLE, {"height": 16, "width": 16, "render_quality": "fast"}, seed=0)
    _, steps, success = floors.play(cartpole, "random", seed=1)
    assert steps == 125 and success is None  # 1000 physics steps at action repeat 8; DCS has no success
    cartpole.close()


def test_summary_gives_the_success_rate_where_episodes_report_it():
    rows = [
        {"env": DOOR, "policy": "random", "episode": "0", "return": "10", "steps": "500", "success": "False"},
        {"env": DOOR, "policy": "random", "episode": "1", "return": "20", "steps": "500", "success": "True"},
        {"env": DOOR, "policy": "random", "episode": "2", "return": "30", "steps": "500", "success": "False"},
        {"env": DOOR, "policy": "random", "episode": "3", "return": "40", "steps": "500", "success": "False"},
        {"env": DOOR, "policy": "constant +1.00", "episode": "0", "return": "50", "steps": "500", "success": "False"},
        {"env": CARTPOLE, "policy": "random", "episode": "0", "return": "7", "steps": "125", "success": ""},
    ]
    summary = {(row["env"], row["floor"]): row for row in floors.summarize(rows)}
    assert summary[DOOR, "uniform random"]["mean"] == 25.0
    assert summary[DOOR, "uniform random"]["success_rate"] == "0.250"
    assert summary[DOOR, "best constant"]["success_rate"] == "0.000"
    assert summary[CARTPOLE, "uniform random"]["success_rate"] == ""


def test_the_command_plays_each_floor_once_and_continues_an_interrupted_file(tmp_path):
    episodes, summary = tmp_path / "episodes.csv", tmp_path / "floors.csv"
    argv = [
        "--env",
        CARTPOLE,
        "-o",
        str(episodes),
        "--summary",
        str(summary),
        "-n",
        "2",
        "--probe-episodes",
        "1",
        "--constants",
        "-0.5",
        "0.5",
    ]
    floors.main(argv)
    with open(episodes, newline="") as f:
        played = list(csv.DictReader(f))
    # 2 random, 1 probe of each constant, then the best constant until it has 2.
    assert [row["policy"] for row in played].count("random") == 2 and len(played) == 5
    assert all(row["success"] == "" for row in played)
    with open(summary, newline="") as f:
        written = list(csv.DictReader(f))
    assert [row["floor"] for row in written] == ["uniform random", "best constant"]
    assert [row["n_episodes"] for row in written] == ["2", "2"]
    floors.main(argv)  # nothing left to play: the file keeps its rows, none added
    with open(episodes, newline="") as f:
        assert list(csv.DictReader(f)) == played


def test_an_episodes_file_of_other_columns_is_refused_not_appended_to(tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_text("env,policy,episode,return,steps\nX,random,0,1.0,10\n")
    with pytest.raises(ValueError, match=r"episodes\.csv: its columns .* are not this check's"):
        with appended_rows(path, floors.COLUMNS, ("env", "policy", "episode")):
            pass
    assert path.read_text() == "env,policy,episode,return,steps\nX,random,0,1.0,10\n"
