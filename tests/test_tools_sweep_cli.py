"""``sb3_core.zoo.sweep`` without a cluster: the grid, its folders and commands, one-line errors for bad input, and the
results files and figure from ``evaluations.npz`` files laid out as a sweep writes them."""

from __future__ import annotations

import csv
import math
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_core.zoo import sweep, sweep_results
from sb3_core.zoo.world_model_health import HEALTH_COLUMNS

CLEAN, DYNAMIC = "DCS/cartpole-swingup-clean-v0", "DCS/cartpole-swingup-dynamic-medium-v0"


def _error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        sweep.run(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_grid_file_makes_distinct_folders_and_passes_variant_params(tmp_path, capsys):
    grid = tmp_path / "grid.yml"
    grid.write_text(
        yaml.safe_dump(
            {
                "envs": [CLEAN, DYNAMIC],
                "seeds": [0, 1],
                "train_args": ["--eval-episodes", "10"],
                "variants": {
                    "coresac": {"algo": "coresac", "conf": "coresac-cpu"},
                    "coresac-joint": {
                        "algo": "coresac",
                        "conf": "coresac-cpu",
                        "envs": [DYNAMIC],
                        "params": {"critic_model_update": "joint"},
                    },
                },
            }
        )
    )
    sweep.run(["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run"])
    *lines, summary = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 * (2 * 2 + 1 * 2), lines  # state, then command; the joint variant only on dynamic-medium
    assert summary == "sb3_core.zoo.sweep: 6 cells: 0 finished, 6 to run (0 to resume, 6 new)"
    states, commands = lines[::2], lines[1::2]
    joint = [command for state, command in zip(states, commands) if state.startswith("coresac-joint")]
    assert len(joint) == 2 and all(DYNAMIC in s and ": new; step 0" in s for s in states if "joint" in s)
    folder = (tmp_path / "out").resolve()
    assert f"-f {folder}/coresac-joint/DCS-cartpole-swingup-dynamic-medium-v0/seed1 " in joint[1]
    # The printed command is quoted for a shell: pasted, it passes the value rl_zoo3 eval()s to 'joint'.
    words = shlex.split(joint[1])
    assert words[words.index("-params") + 1] == "critic_model_update:'joint'" and "--eval-episodes" in words
    assert not any("-params" in c for s, c in zip(states, commands) if s.startswith("coresac "))


def test_command_line_params_reach_every_grid_cell_over_the_variants_own(tmp_path, capsys):
    grid = tmp_path / "grid.yml"
    grid.write_text(
        yaml.safe_dump(
            {
                "envs": [DYNAMIC],
                "variants": {
                    "coresac": {"algo": "coresac", "conf": "coresac-cpu"},
                    "coresac-joint": {
                        "algo": "coresac",
                        "conf": "coresac-cpu",
                        "params": {"critic_model_update": "joint", "tau": 0.01},
                    },
                },
            }
        )
    )
    argv = ["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run"]
    sweep.run([*argv, "-params", "mixed_precision:'no'", "tau:0.02"])
    commands = capsys.readouterr().out.splitlines()[1::2]
    words = [shlex.split(command) for command in commands]
    params = [cell[cell.index("-params") + 1 : cell.index("--num-threads")] for cell in words]
    assert params == [
        ["mixed_precision:'no'", "tau:0.02"],
        ["critic_model_update:'joint'", "tau:0.02", "mixed_precision:'no'"],
    ]
    assert "give either -conf or --grid" in _error(capsys, [*argv, "-conf", "coresac-cpu"])


def test_a_variant_with_its_own_seeds_runs_those_and_seed_picks_among_them(tmp_path, capsys):
    grid = tmp_path / "grid.yml"
    grid.write_text(
        yaml.safe_dump(
            {
                "envs": [DYNAMIC],
                "seeds": [0, 1, 2],
                "variants": {
                    "coresac": {"algo": "coresac", "conf": "coresac-cpu"},
                    "coresac-clean": {"algo": "coresac", "conf": "coresac-cpu", "envs": [CLEAN], "seeds": [0, 1]},
                },
            }
        )
    )

    def cells(*extra: str) -> list[tuple[str, str]]:
        sweep.run(["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run", *extra])
        states = capsys.readouterr().out.splitlines()[:-1:2]  # the last line sums the grid up
        return [(state.split()[0], state.split(" seed ")[1].split(":")[0]) for state in states]

    assert cells() == [
        ("coresac", "0"),
        ("coresac", "1"),
        ("coresac", "2"),
        ("coresac-clean", "0"),
        ("coresac-clean", "1"),
    ]
    assert cells("--seed", "1", "2") == [("coresac", "1"), ("coresac", "2"), ("coresac-clean", "1")]


def _complete_checkpoint(run: Path, steps: int) -> None:
    """The files of a complete checkpoint (empty, with the manifest that names them): what the sweep resumes from."""
    import json

    from sb3_core.zoo.runs import checkpoint_files

    files = checkpoint_files(run, steps)
    for path in files.values():
        path.write_bytes(b"")
    record = {"steps": steps, "files": {key: path.name for key, path in files.items()}}
    files["model"].with_suffix(".complete").write_text(json.dumps(record))


def _progress_csv(run: Path, rows: list[tuple[int, float]]) -> None:
    """SB3's progress.csv columns that the sweep's progress reads: total steps and the attempt's steps per second."""
    lines = ["time/fps,time/total_timesteps,train/actor_loss"] + [f"{fps},{steps},0.1" for steps, fps in rows]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")


def test_dry_run_shows_each_cells_step_last_evaluation_rate_and_time_left(tmp_path, capsys):
    import json

    folder = tmp_path / "sweep"
    name = CLEAN.replace("/", "-")
    # Seed 0: running in its resumed (second) folder, at step 3000 of 10000, 2.5 steps/s in this attempt.
    first = _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1000], np.array([[5.0, 7.0]]))
    _complete_checkpoint(first, 1500)
    running = _fake_run(folder, "sac", "sac", CLEAN, 0, 2, [1000, 2000], np.array([[5.0, 7.0], [20.0, 30.0]]))
    for run in (first, running):
        (run / name / "args.yml").write_text(yaml.safe_dump({"env": CLEAN, "algo": "sac", "n_timesteps": 10_000}))
    _progress_csv(first, [(1000, 4.0), (1600, 4.0)])
    _progress_csv(running, [(2000, 2.5), (3000, 2.5)])
    # Seed 1: stopped at its checkpoint (no progress.csv); its one ended attempt ran 2000 steps in 1000 s.
    stopped = _fake_run(folder, "sac", "sac", CLEAN, 1, 1, [1000], np.array([[1.0, 3.0]]))
    (stopped / name / "args.yml").write_text(yaml.safe_dump({"env": CLEAN, "algo": "sac", "n_timesteps": 10_000}))
    _complete_checkpoint(stopped, 2000)
    records = [{"argv": ["python"], "resume_step": 0}, {"status": "failed", "steps": 2000, "wall_s": 1000.0}]
    (stopped.parent.parent / sweep.ATTEMPTS_FILE).write_text("".join(json.dumps(r) + "\n" for r in records))

    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "0", "1", "2", "--dry-run"])
    *lines, summary = capsys.readouterr().out.splitlines()
    states = lines[::2]
    assert summary == "sb3_core.zoo.sweep: 3 cells: 0 finished, 3 to run (2 to resume, 1 new)"
    # 7000 steps left at 2.5 steps/s: 2800 s, 47 minutes; 8000 at 2 steps/s: 4000 s, 1 h 7 min.
    assert states == [
        f"sac {CLEAN} seed 0: resume from step 1500; step 3000/10000 (30.0%), last evaluation at step 2000: 25.0, "
        "2.50 steps/s, about 47m left",
        f"sac {CLEAN} seed 1: resume from step 2000; step 2000/10000 (20.0%), last evaluation at step 1000: 2.0, "
        "2.00 steps/s, about 1h 07m left",
        f"sac {CLEAN} seed 2: new; step 0 (target not recorded yet), no evaluation yet, no measured rate yet",
    ]


def test_dry_run_rate_is_the_recent_one_not_the_attempts_average_with_its_fast_warm_up(tmp_path, capsys):
    folder = tmp_path / "sweep"
    name = CLEAN.replace("/", "-")
    run = _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1000], np.array([[5.0, 7.0]]))
    (run / name / "args.yml").write_text(yaml.safe_dump({"env": CLEAN, "algo": "sac", "n_timesteps": 10_000}))
    # 1000 warm-up steps in 20 s, then 1000 steps with updates in 1000 s: SB3's fps (2000 / 1020 s) says 1.96 steps/s,
    # the last two rows 1 step/s; 8000 steps are left.
    lines = ["time/fps,time/time_elapsed,time/total_timesteps", "50,20,1000", "1,1020,2000"]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")
    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "0", "--dry-run"])
    state = capsys.readouterr().out.splitlines()[0]
    assert state.endswith("1.00 steps/s, about 2h 14m left"), state  # 8000 s


def test_dry_run_rate_is_the_median_of_recent_intervals_so_one_slow_stretch_does_not_swing_it(tmp_path, capsys):
    folder = tmp_path / "sweep"
    name = CLEAN.replace("/", "-")
    run = _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1000], np.array([[5.0, 7.0]]))
    (run / name / "args.yml").write_text(yaml.safe_dump({"env": CLEAN, "algo": "sac", "n_timesteps": 10_000}))
    # Twelve intervals of 500 steps: the oldest two at 1 step/s fall outside the newest ten, which take 125 s (4
    # steps/s) except the last, at 250 s (2 steps/s, another job on the core). The median of the ten is 4 steps/s;
    # the last interval alone would say 2. 3500 steps are left: 875 s at 4 steps/s.
    seconds = [500.0, 500.0] + [125.0] * 9 + [250.0]
    times = np.cumsum([0.0] + seconds)
    lines = ["time/fps,time/time_elapsed,time/total_timesteps"]
    lines += [f"3,{t:.0f},{500 * (k + 1)}" for k, t in enumerate(times)]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")
    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "0", "--dry-run"])
    state = capsys.readouterr().out.splitlines()[0]
    assert "step 6500/10000" in state, state
    assert state.endswith("4.00 steps/s, about 15m left"), state  # 875 s, to the nearest minute


def test_dry_run_rate_leaves_out_warm_up_rows_logged_before_the_first_update(tmp_path, capsys):
    folder = tmp_path / "sweep"
    name = CLEAN.replace("/", "-")
    run = _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1000], np.array([[5.0, 7.0]]))
    (run / name / "args.yml").write_text(yaml.safe_dump({"env": CLEAN, "algo": "sac", "n_timesteps": 10_000}))
    # Three warm-up rows (no train/ value) 500 steps apart at 100 steps/s, then two rows with updates at 2 steps/s:
    # the median of all four intervals would be 100 steps/s; of those after the first update, 2. 8000 steps are
    # left.
    lines = [
        "time/fps,time/time_elapsed,time/total_timesteps,train/actor_loss",
        "100,5,500,",
        "100,10,1000,",
        "100,15,1500,",
        "50,20,1600,0.1",
        "10,220,2000,0.2",
    ]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")
    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "0", "--dry-run"])
    state = capsys.readouterr().out.splitlines()[0]
    assert state.endswith("2.00 steps/s, about 1h 07m left"), state  # 4000 s


def test_params_values_reach_rl_zoo3_as_the_python_objects_they_were():
    cell = sweep.Cell(
        sweep.Variant("v", "coresac", params=(("policy_kwargs", {"net_arch": [16]}), ("tau", 0.01))),
        CLEAN,
        3,
        Path("/s"),
    )
    argv = sweep.train_argv(cell, ["-P"], resume_from=Path("/s/run_1"))
    words = argv[argv.index("-params") + 1 : argv.index("-P")]
    # rl_zoo3's StoreDict: key before the first ":", eval() of the rest.
    assert {w.split(":", 1)[0]: eval(w.split(":", 1)[1]) for w in words} == {
        "policy_kwargs": {"net_arch": [16]},
        "tau": 0.01,
    }
    assert argv[-2:] == ["-i", "/s/run_1"] and argv[argv.index("--seed") + 1] == "3"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algo", "sacc", "--env", CLEAN], "unknown algo 'sacc'"),
        (["--algo", "coresac", "--env", "DCS/cartpole-swingup-clean-v9"], "unknown env ID"),
        (
            ["--algo", "coresac", "--env", CLEAN, "-conf", "coresac-cpux"],
            "conf 'coresac-cpux' is neither a packaged config",
        ),
        (
            ["--algo", "coresac", "--env", "DCS/cheetah-run-dynamic-easy-v0", "-conf", "coresac-cpu"],
            "no entry for env ID",
        ),
        (["--algo", "coresac", "sac", "--env", CLEAN, "-conf", "coresac-cpu"], "give -conf ALGO=CONF"),
        (["--algo", "coresac", "--env", CLEAN, "-params", "tau:0.0.1"], "-params tau:0.0.1"),
        (["--algo", "coresac", "--env", CLEAN, "-params", "taux:0.1"], "unknown hyperparameter 'taux'"),
        (["--algo", "sac", "--env", CLEAN, "-params", "tau:'x'"], "'tau'"),
        (["--algo", "coresac"], "has no env IDs"),
        (["--env", CLEAN], "give --algo"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, capsys, argv, message):
    err = _error(capsys, ["-f", str(tmp_path / "out"), *argv])
    assert err.startswith("sb3_core.zoo.sweep: error:") and message in err, err
    assert not (tmp_path / "out").exists()


def test_bad_grid_file_is_one_error_line(tmp_path, capsys):
    grid = tmp_path / "grid.yml"
    grid.write_text(yaml.safe_dump({"envs": [CLEAN], "variants": {"a": {"algo": "sac", "lr": 1}}}))
    assert "variant 'a': unknown key(s) ['lr']" in _error(capsys, ["-f", str(tmp_path), "--grid", str(grid)])
    grid.write_text(yaml.safe_dump({"env": [CLEAN], "variants": {"a": {"algo": "sac"}}}))
    assert "unknown key(s) ['env']" in _error(capsys, ["-f", str(tmp_path), "--grid", str(grid)])
    grid.write_text(yaml.safe_dump({"envs": [CLEAN], "variants": {"a b": {"algo": "sac"}}}))
    assert "variant name 'a b'" in _error(capsys, ["-f", str(tmp_path), "--grid", str(grid)])
    assert "No such file" in _error(capsys, ["-f", str(tmp_path), "--grid", str(tmp_path / "none.yml")])


def test_a_grid_conf_that_is_not_yaml_is_refused_before_any_of_it_is_imported(tmp_path, capsys):
    """rl_zoo3 runs a Python config (a .py file, or a module it imports); a grid may come from anyone, so its conf is
    read as YAML only, and the refusal comes before any name is looked up (looking up ``this.x`` imports ``this``)."""
    import sys

    marker = tmp_path / "ran"
    script = tmp_path / "evil.py"
    script.write_text(f"open({str(marker)!r}, 'w').close()\nhyperparams = {{}}\n")
    grid = tmp_path / "grid.yml"
    for conf in ("this", "this.zen", str(script)):
        sys.modules.pop("this", None)
        grid.write_text(yaml.safe_dump({"envs": [CLEAN], "variants": {"a": {"algo": "coresac", "conf": conf}}}))
        err = _error(capsys, ["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run"])
        assert f"conf {conf!r} is neither a packaged config" in err and "YAML only" in err, err
        assert "this" not in sys.modules and not marker.exists()
    # A YAML path and a packaged name still pass.
    (tmp_path / "mine.yml").write_text(yaml.safe_dump({CLEAN: {"n_timesteps": 100}}))
    for conf in (str(tmp_path / "mine.yml"), "coresac-cpu"):
        grid.write_text(yaml.safe_dump({"envs": [CLEAN], "variants": {"a": {"algo": "coresac", "conf": conf}}}))
        sweep.run(["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run"])
        assert "coresac" in capsys.readouterr().out


def _fake_run(
    folder: Path, variant: str, algo: str, env_id: str, seed: int, k: int, steps: list[int], returns: np.ndarray
) -> Path:
    """A run folder as the training entry point lays it out, with only what the results read."""
    name = env_id.replace("/", "-")
    run = folder / variant / name / f"seed{seed}" / algo / f"{name}_{k}"
    (run / name).mkdir(parents=True)
    with open(run / name / "args.yml", "w") as f:
        yaml.safe_dump({"env": env_id, "algo": algo, "env_kwargs": {}}, f)
    np.savez(run / "evaluations.npz", timesteps=np.array(steps), results=returns, ep_lengths=np.ones_like(returns))
    return run


def test_results_carry_the_success_rate_where_the_evaluations_recorded_successes(tmp_path):
    """The door's is_success reaches evaluations.npz as SB3's "successes"; results.csv gives its share per
    evaluation, blank for envs without it, and reads it back as a float (None where blank)."""
    folder = tmp_path / "sweep"
    door = "Robosuite/door-panda-color-lighting-v0"
    run = _fake_run(folder, "coresac", "coresac", door, 0, 1, [20_000, 40_000], np.array([[3.0, 4.0], [90.0, 300.0]]))
    with np.load(run / "evaluations.npz") as data:
        arrays = dict(data)
    np.savez(run / "evaluations.npz", **arrays, successes=np.array([[False, False], [False, True]]))
    _fake_run(folder, "coresac", "coresac", CLEAN, 0, 1, [1250], np.array([[1.0, 2.0]]))
    sweep_results.write_results(folder)
    rows = {(r["env"], r["env_steps"]): r for r in sweep_results.read_results(folder / "results.csv")}
    assert rows[(door, 20_000)]["success_rate"] == 0.0 and rows[(door, 40_000)]["success_rate"] == 0.5
    assert rows[(CLEAN, 10_000)]["success_rate"] is None


def test_results_summary_and_plot_from_a_sweep_folder(tmp_path):
    folder = tmp_path / "sweep"
    # cartpole: action repeat 8, so 1250 agent steps are 10K environment steps.
    a0 = _fake_run(folder, "coresac", "coresac", CLEAN, 0, 1, [1250, 2500], np.array([[10.0, 12.0], [20.0, 24.0]]))
    a1 = _fake_run(folder, "coresac", "coresac", CLEAN, 1, 1, [1250, 2500], np.array([[30.0, 30.0], [40.0, 44.0]]))
    # An interrupted then resumed seed: the newest run folder holds the whole curve.
    _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1250], np.array([[1.0, 1.0]]))
    b0 = _fake_run(folder, "sac", "sac", CLEAN, 0, 2, [1250, 2500], np.array([[1.0, 1.0], [5.0, 7.0]]))

    paths = sweep_results.write_results(folder, steps=[10_000, 20_000])
    assert [p.name for p in paths] == ["results.csv", "cells.csv", "summary.csv", "summary.md"]
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["variant"], r["seed"], r["env_steps"], r["agent_steps"]) for r in rows] == [
        ("coresac", "0", "10000", "1250"),
        ("coresac", "0", "20000", "2500"),
        ("coresac", "1", "10000", "1250"),
        ("coresac", "1", "20000", "2500"),
        ("sac", "0", "10000", "1250"),
        ("sac", "0", "20000", "2500"),
    ]
    assert rows[1]["mean_return"] == "22.000" and rows[1]["std_return"] == f"{np.std([20, 24], ddof=1):.3f}"
    # Stored relative to the sweep folder (no machine's absolute path), read back as the absolute folder.
    assert rows[1]["n_episodes"] == "2" and rows[1]["run_dir"] == a0.relative_to(folder).as_posix()
    assert {r["run_dir"] for r in sweep_results.read_results(paths[0]) if r["variant"] == "sac"} == {str(b0.resolve())}
    assert rows[1]["finished"] == "False"  # no final model in these folders

    summary = {
        (s.variant, s.env_steps): s for s in sweep_results.summarize(sweep_results.read_results(paths[0]), [20_000])
    }
    coresac = summary[("coresac", 20_000)]
    assert coresac.n_seeds == 2 and coresac.mean == pytest.approx(32.0)
    assert coresac.stderr == pytest.approx(np.std([22.0, 42.0], ddof=1) / math.sqrt(2))
    assert math.isnan(summary[("sac", 20_000)].stderr)
    markdown = (folder / "summary.md").read_text()
    assert "| variant | algo | env | 10K env steps | 20K env steps |" in markdown
    assert f"| coresac | coresac | `{CLEAN}` | 20.5 ± 9.5 (2 seeds) | 32.0 ± 10.0 (2 seeds) |" in markdown
    assert f"| sac | sac | `{CLEAN}` | 1.0 (1 seed) | 6.0 (1 seed) |" in markdown
    # Default steps: each row's last step that every seed reached.
    assert {s.env_steps for s in sweep_results.summarize(sweep_results.read_results(paths[0]))} == {20_000}

    drawn = {c.label: c for c in sweep_results.curves(sweep_results.read_results(paths[0]))}
    assert list(drawn[f"coresac {CLEAN}"].mean) == [20.5, 32.0] and drawn[f"coresac {CLEAN}"].n_runs == 2
    # One seed: the band is the standard error over that evaluation's episodes.
    # (rel: the CSV keeps 3 decimals)
    assert drawn[f"sac {CLEAN}"].stderr[1] == pytest.approx(np.std([5, 7], ddof=1) / math.sqrt(2), rel=1e-3)
    out = sweep_results.plot_results(paths[0], tmp_path / "curves.png")
    assert out.is_file() and out.stat().st_size > 1000
    assert a1.is_dir()
    # sb3_core.zoo.plot draws a sweep's results.csv too.
    from sb3_core.zoo import plot

    assert plot.run([str(paths[0]), "-o", str(tmp_path / "plot.png")]).stat().st_size > 1000


def test_a_damaged_evaluations_file_is_skipped_with_a_note_by_the_results_and_the_dry_run(tmp_path, capsys):
    """An evaluations.npz cut short by a kill while it was written: results.csv leaves that run out, naming the file,
    and the dry run shows the cell without an evaluation, instead of either ending in a traceback."""
    folder = tmp_path / "sweep"
    _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1250], np.array([[4.0, 6.0]]))
    damaged = _fake_run(folder, "sac", "sac", CLEAN, 1, 1, [1250], np.array([[1.0, 1.0]]))
    whole = (damaged / "evaluations.npz").read_bytes()
    (damaged / "evaluations.npz").write_bytes(whole[: len(whole) // 2])
    sweep_results.write_results(folder, steps=[10_000])
    with open(folder / "results.csv", newline="") as f:
        assert [(r["seed"], r["mean_return"]) for r in csv.DictReader(f)] == [("0", "5.000")]
    assert f"skipping {damaged / 'evaluations.npz'}: damaged" in capsys.readouterr().err
    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "0", "1", "--dry-run"])
    states = capsys.readouterr().out.splitlines()[:-1:2]
    assert "last evaluation at step 1250: 5.0" in states[0] and "no evaluation yet" in states[1], states


def test_run_dirs_are_stored_relative_to_the_sweep_folder_and_old_absolute_rows_still_read(tmp_path):
    import shutil

    folder = tmp_path / "sweep"
    _fake_run(folder, "sac", "sac", CLEAN, 0, 1, [1250], np.array([[1.0, 2.0]]))
    sweep_results.write_results(folder)
    text = (folder / "results.csv").read_text()
    assert str(tmp_path) not in text and "\r" not in text  # no machine's path; LF line endings
    # The sweep folder moved (another machine, a copy): its rows name the runs where they are now.
    moved = shutil.move(folder, tmp_path / "elsewhere")
    (row,) = sweep_results.read_results(Path(moved) / "results.csv")
    run = Path(moved) / "sac" / "DCS-cartpole-swingup-clean-v0" / "seed0" / "sac" / "DCS-cartpole-swingup-clean-v0_1"
    assert row["run_dir"] == str(run.resolve()) and Path(str(row["run_dir"])).is_dir()
    # A results file copied out of its sweep folder (benchmarks/results/NAME/): name the sweep folder.
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(Path(moved) / "results.csv", shipped)
    assert sweep_results.read_results(shipped / "results.csv", folder=moved)[0]["run_dir"] == str(run.resolve())
    # Files written before run_dir was relative hold absolute paths from the machine that ran them: kept as they are.
    old = tmp_path / "old.csv"
    old.write_text(text.replace(f",{run.relative_to(moved).as_posix()}", ",/other/machine/run_1"))
    assert sweep_results.read_results(old)[0]["run_dir"] == "/other/machine/run_1"


def test_a_running_seed_is_drawn_apart_from_the_finished_seeds_of_its_cell():
    def row(seed: int, steps: int, mean: float, finished: bool) -> dict[str, object]:
        return {
            "variant": "sac",
            "env": CLEAN,
            "seed": seed,
            "env_steps": steps,
            "mean_return": mean,
            "std_return": 1.0,
            "n_episodes": 5,
            "finished": finished,
        }

    rows = [
        row(0, 10_000, 1.0, True),
        row(0, 20_000, 3.0, True),
        row(1, 10_000, 5.0, True),
        row(1, 20_000, 7.0, True),
        row(2, 10_000, 9.0, False),
    ]
    drawn = {c.label: c for c in sweep_results.curves(rows)}
    assert set(drawn) == {f"sac {CLEAN}", f"sac {CLEAN} (in progress)"}
    assert list(drawn[f"sac {CLEAN}"].env_steps) == [10_000, 20_000] and drawn[f"sac {CLEAN}"].n_runs == 2
    assert list(drawn[f"sac {CLEAN}"].mean) == [3.0, 5.0]
    assert list(drawn[f"sac {CLEAN} (in progress)"].mean) == [9.0]
    # With no seed finished, all seeds stay one curve, as before.
    unfinished = [{**r, "finished": False} for r in rows]
    assert [c.label for c in sweep_results.curves(unfinished)] == [f"sac {CLEAN}"]


def test_results_reader_rejects_other_csv_files(tmp_path):
    other = tmp_path / "curve.csv"
    other.write_text("label,env_steps,mean,stderr,n_runs\n")
    with pytest.raises(ValueError, match="not a sweep results file"):
        sweep_results.read_results(other)
    from sb3_core.zoo import plot

    with pytest.raises(SystemExit):
        plot.run([str(other), "-o", str(tmp_path / "x.png")])
    assert not (tmp_path / "x.png").exists()


def test_finished_cells_recorded_elsewhere_are_skipped_and_kept(tmp_path, capsys):
    """A sweep continued on another machine from a copy of a shipped results folder (``recorded/``): its finished
    cells are neither rerun nor dropped from the results; a recorded unfinished cell runs; the sweep's own last
    results.csv never counts (a run folder moved away here is not finished)."""
    from sb3_core.zoo.sweep import Cell, Variant, cell_progress, cell_state

    folder = tmp_path / "sweep"
    _fake_run(folder, "coresac", "coresac", CLEAN, 0, 1, [1250], np.array([[10.0, 12.0]]))
    sweep_results.write_results(folder)
    with open(folder / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    elsewhere = "/other/machine/sac/DCS-cartpole-swingup-clean-v0/seed3/sac/DCS-cartpole-swingup-clean-v0_1"
    recorded = [
        {
            **rows[0],
            "algo": "sac",
            "variant": "sac",
            "seed": "3",
            "agent_steps": str(n),
            "env_steps": str(8 * n),
            "finished": "True",
            "run_dir": elsewhere,
        }
        for n in (1250, 2500)
    ]
    unfinished = {**rows[0], "variant": "sac", "algo": "sac", "seed": "4", "finished": "False"}
    own = {**rows[0], "variant": "sac", "algo": "sac", "seed": "5", "finished": "True"}
    with open(folder / "results.csv", "a", newline="") as f:
        columns = sweep_results.RESULT_COLUMNS + sweep_results.OPTIONAL_RESULT_COLUMNS
        csv.DictWriter(f, fieldnames=columns).writerow(own)  # as if its folder had moved
    (folder / "recorded").mkdir()
    with open(folder / "recorded" / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows([*recorded, unfinished])

    def state(seed: int):
        return cell_state(Cell(Variant("sac", "sac"), CLEAN, seed, folder.resolve()))

    assert state(3).finished == Path(elsewhere) and state(3).steps == 2500 and state(3).resume_from is None
    assert state(4).finished is None and state(5).finished is None
    # Its final model is on the other machine: no final evaluation is due here (it would fail, as it did once).
    from sb3_core.zoo.final_evaluation import needs_final_evaluation

    assert not needs_final_evaluation(Cell(Variant("sac", "sac"), CLEAN, 3, folder.resolve()), 20)
    # The dry run reports the recorded cell's steps and last return, not "step 0, no evaluation yet".
    progress = cell_progress(Cell(Variant("sac", "sac"), CLEAN, 3, folder.resolve()))
    assert (progress.steps, progress.target, progress.last_eval) == (2500, 2500, (2500, float(rows[0]["mean_return"])))
    assert progress.describe() == f"step 2500/2500 (100.0%), last evaluation at step 2500: {progress.last_eval[1]:.1f}"
    # The dry run ends with the grid's count: the recorded cell is finished, the unfinished one is to run.
    sweep.run(["-f", str(folder), "--algo", "sac", "--env", CLEAN, "--seed", "3", "4", "--dry-run"])
    summary = capsys.readouterr().out.splitlines()[-1]
    assert summary == "sb3_core.zoo.sweep: 2 cells: 1 finished, 1 to run (0 to resume, 1 new)"

    sweep_results.write_results(folder)
    kept = [(r["variant"], r["seed"], r["agent_steps"]) for r in sweep_results.read_results(folder / "results.csv")]
    assert kept == [("coresac", 0, 1250), ("sac", 3, 1250), ("sac", 3, 2500)]


def test_cells_csv_sums_each_cells_attempts_counts_unended_ones_and_keeps_recorded_cells(tmp_path):
    import json
    import shutil

    folder = tmp_path / "sweep"
    run = _fake_run(folder, "sac", "sac", CLEAN, 2, 2, [1250], np.array([[1.0, 1.0]]))
    argv = ["python", "-m", "sb3_core.zoo.train", "--algo", "sac", "--env", CLEAN, "--seed", "2"]
    # The first attempt was recorded before the sweep wrote the machine fields.
    records = [
        {"start": "t0", "host": "a", "argv": argv},  # killed: no end record, Ray ran it again
        {
            "start": "t1",
            "host": "b",
            "argv": argv,
            "commit": "abc123",
            "precision": "fp32",
            "cpu_capability": "AVX512",
            "machine": "b:2ef55406",
        },
        {"status": "finished", "exit_code": 0, "steps": 2500, "wall_s": 10.5},
    ]
    (run.parent.parent / "sweep_attempts.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    sweep_results.write_results(folder)
    expected = {
        "variant": "sac",
        "algo": "sac",
        "env": CLEAN,
        "seed": "2",
        "status": "finished",
        "agent_steps": "2500",
        "attempts": "2",
        "wall_s": "10.5",
        "unended": "1",
        "trained_s": "",
        "hosts": "a b",
        "commits": "? abc123",
        "precisions": "? fp32",
        "cpu_capabilities": "? AVX512",
        "machines": "? b:2ef55406",
        **dict.fromkeys(HEALTH_COLUMNS, ""),
    }  # SAC has no contrastive loss
    with open(folder / "cells.csv", newline="") as f:
        assert list(csv.DictReader(f)) == [expected]
    shutil.rmtree(folder / "sac")
    sweep_results.write_results(folder)  # the sweep's own last cells.csv does not count
    with open(folder / "cells.csv", newline="") as f:
        assert list(csv.DictReader(f)) == []
    (folder / "recorded").mkdir()
    with open(folder / "recorded" / "cells.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=sweep_results.CELL_COLUMNS)
        writer.writeheader()
        writer.writerow(expected)
    sweep_results.write_results(folder)  # a recorded cell whose folder is not here keeps its row
    with open(folder / "cells.csv", newline="") as f:
        assert list(csv.DictReader(f)) == [expected]


def test_cells_csv_records_the_contrastive_loss_against_chance_over_a_resumed_runs_folders(tmp_path):
    import json

    folder = tmp_path / "sweep"
    first = _fake_run(folder, "coresac", "coresac", CLEAN, 0, 1, [1250], np.array([[1.0, 1.0]]))
    resumed = _fake_run(folder, "coresac", "coresac", CLEAN, 0, 2, [1250, 2500], np.array([[1.0, 1.0]] * 2))
    chance = math.log(16 * 15)
    # Agent steps x 8 (cartpole's action repeat) = environment steps. The first folder holds no chance column (a
    # run logged before it existed): ln(N) comes from its config instead.
    (first / "DCS-cartpole-swingup-clean-v0" / "config.yml").write_text("batch_size: 16\nsequence_length: 16\n")
    header = "time/total_timesteps,train/contrastive_loss"
    (first / "progress.csv").write_text(f"{header}\n625,5.5\n1250,5.47\n1375,\n1500,5.40\n")
    (resumed / "progress.csv").write_text(
        f"{header},train/contrastive_chance\n2500,4.80,{chance}\n2625,4.70,{chance}\n6250,3.1,{chance}\n"
    )
    argv = ["python", "-m", "sb3_core.zoo.train", "--algo", "coresac", "--env", CLEAN, "--seed", "0"]
    (first.parent.parent / "sweep_attempts.jsonl").write_text(json.dumps({"start": "t0", "host": "a", "argv": argv}))
    sweep_results.write_results(folder)
    with open(folder / "cells.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["contrastive_chance"] == f"{chance:.3f}" == "5.481"
    # The first row logged at or after each step: 10K in the first folder, 20K and 50K in the resumed one.
    assert (row["contrastive_10k"], row["contrastive_20k"], row["contrastive_50k"]) == ("5.470", "4.800", "3.100")
    assert row["below_0.9_chance_env_steps"] == "20000"  # 4.80 < 0.9 ln(240) = 4.933; 5.40 at 12K is not

    (resumed / "progress.csv").write_text(f"{header},train/contrastive_chance\n2500,5.4,{chance}\n")
    sweep_results.write_results(folder)
    with open(folder / "cells.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["contrastive_50k"] == "" and row["below_0.9_chance_env_steps"] == "not by 20000"


def test_cells_csv_counts_the_training_time_behind_a_resumed_cells_model_without_its_lost_work(tmp_path):
    import json

    folder = tmp_path / "sweep"
    parts = [_fake_run(folder, "coresac", "coresac", CLEAN, 0, k, [1250], np.array([[1.0, 1.0]])) for k in (1, 2, 3)]
    name = CLEAN.replace("/", "-")
    header = "time/total_timesteps,time/time_elapsed"
    # Part 1 was killed at 1500 steps and resumed from its 1000-step checkpoint: its last 100 s were lost. Part 2
    # was killed at 2500 and resumed from 2000; part 3 is the newest. A row without a time (evaluation) is skipped.
    (parts[0] / "progress.csv").write_text(f"{header}\n500,100\n1000,200\n1500,300\n")
    (parts[1] / "progress.csv").write_text(f"{header}\n1125,50\n1250,\n2000,400\n2500,500\n")
    (parts[2] / "progress.csv").write_text(f"{header}\n2125,10\n3000,250\n")
    for part, previous, step in ((parts[1], parts[0], 1000), (parts[2], parts[1], 2000)):
        with open(part / name / "args.yml", "w") as f:
            yaml.safe_dump(
                {
                    "env": CLEAN,
                    "algo": "coresac",
                    "env_kwargs": {},
                    "continues_run": f"../{previous.name}",
                    "resume_step": step,
                },
                f,
            )
    argv = ["python", "-m", "sb3_core.zoo.train", "--algo", "coresac", "--env", CLEAN, "--seed", "0"]
    (parts[0].parent.parent / "sweep_attempts.jsonl").write_text(json.dumps({"start": "t0", "argv": argv}) + "\n")
    sweep_results.write_results(folder)
    with open(folder / "cells.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["trained_s"] == f"{200 + 400 + 250:.1f}" and row["wall_s"] == "0" and row["unended"] == "1"
    (parts[2] / "progress.csv").write_text(f"{header}\n")  # the newest part has logged no time yet
    sweep_results.write_results(folder)
    with open(folder / "cells.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["trained_s"] == f"{200 + 400:.1f}"


def test_sweep_modules_import_each_other_one_way():
    """sweep -> sweep_results -> variant_gap -> window_means -> plot -> sweep_folder, at module level or inside
    functions: no circle."""
    import ast

    import sb3_core.zoo

    order = ["sweep", "sweep_results", "variant_gap", "window_means", "plot", "sweep_folder"]

    def imported(module: str) -> set[str]:
        tree = ast.parse((Path(sb3_core.zoo.__file__).parent / f"{module}.py").read_text())
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "sb3_core.zoo":
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sb3_core.zoo."):
                names.add(node.module.split(".")[2])
            elif isinstance(node, ast.Import):
                names |= {a.name.split(".")[2] for a in node.names if a.name.startswith("sb3_core.zoo.")}
        return names & set(order)

    for i, module in enumerate(order):
        assert imported(module) <= set(order[i + 1 :]), (module, imported(module))


@pytest.mark.parametrize(
    "grid", sorted((Path(__file__).parents[1] / "benchmarks" / "grids").glob("*.yml")), ids=lambda path: path.name
)
def test_shipped_grid_files_check_and_list_every_cell(tmp_path, capsys, grid):
    spec = yaml.safe_load(grid.read_text())
    expected = sum(
        len(variant.get("envs", spec["envs"])) * len(variant.get("seeds", spec["seeds"]))
        for variant in spec["variants"].values()
    )
    sweep.run(["-f", str(tmp_path / "out"), "--grid", str(grid), "--dry-run"])
    *lines, summary = capsys.readouterr().out.splitlines()
    states, commands = lines[::2], lines[1::2]
    assert len(states) == expected and all(": new; step 0" in state for state in states), states
    assert summary == f"{sweep.PROG}: {expected} cells: 0 finished, {expected} to run (0 to resume, {expected} new)"
    for state, command in zip(states, commands):
        variant = spec["variants"][state.split()[0]]
        words = shlex.split(command)
        assert words[words.index("--algo") + 1] == variant["algo"], command
        for key in variant.get("params", {}):
            assert any(word.startswith(f"{key}:") for word in words), (key, command)


def test_summary_table_keeps_the_asked_steps_before_any_run_reaches_them(tmp_path):
    """A long grid's first stops: the 250K and 500K columns are there, filled with "–", and an empty table says so."""
    folder = tmp_path / "sweep"
    _fake_run(folder, "coresac", "coresac", CLEAN, 0, 1, [1250, 12500], np.array([[10.0, 12.0], [20.0, 24.0]]))
    sweep_results.write_results(folder, steps=[100_000, 500_000])
    lines = (folder / "summary.md").read_text().splitlines()
    assert lines[:3] == [
        "| variant | algo | env | 100K env steps | 500K env steps |",
        "|---|---|---|---|---|",
        f"| coresac | coresac | `{CLEAN}` | 22.0 (1 seed) | – |",
    ]
    empty = sweep_results.summary_markdown([], [250_000, 500_000]).splitlines()
    assert empty[:2] == ["| variant | algo | env | 250K env steps | 500K env steps |", "|---|---|---|---|---|"]
    assert empty[-1] == "No run has an evaluation at these steps yet."
    assert sweep_results.summary_markdown([]).splitlines()[:2] == ["| variant | algo | env |", "|---|---|---|"]


def test_window_means_average_each_cells_evaluations_per_window_and_mark_partial_ones(tmp_path, capsys):
    """A long run's curve per 100K steps: (start, end] windows, step 0 in none, a running cell's short last window
    says how many evaluations it holds."""
    from sb3_core.zoo import window_means

    def row(variant: str, seed: int, step: int, value: float, finished: object) -> dict[str, object]:
        return {
            "algo": variant,
            "variant": variant,
            "env": DYNAMIC,
            "seed": seed,
            "env_steps": step,
            "mean_return": value,
            "finished": finished,
        }

    rows = [row("coresac", 0, 0, 1000.0, True)]  # before training: in no window
    rows += [row("coresac", 0, step, step / 1000, True) for step in range(50_000, 200_001, 50_000)]
    rows += [
        row("coresac", 1, 50_000, 7.0, "False"),
        row("coresac", 1, 100_000, 9.0, "False"),
        row("coresac", 1, 150_000, 11.0, "False"),
    ]
    means = window_means.window_means(rows, 100_000)
    assert [(m.seed, m.window_start, m.window_end, m.n_evals, m.mean, m.finished) for m in means] == [
        (0, 0, 100_000, 2, 75.0, True),
        (0, 100_000, 200_000, 2, 175.0, True),
        (1, 0, 100_000, 2, 8.0, False),
        (1, 100_000, 200_000, 1, 11.0, False),
    ]
    table = window_means.windows_markdown(means).splitlines()
    assert table[0] == "| variant | algo | env | seed | 0–100K | 100K–200K |"
    assert table[2] == f"| coresac | coresac | `{DYNAMIC}` | 0 | 75.0 | 175.0 |"
    assert table[3] == f"| coresac | coresac | `{DYNAMIC}` | 1 (unfinished) | 8.0 | 11.0 (1 of 2 evals) |"
    with pytest.raises(ValueError, match="positive"):
        window_means.window_means(rows, 0)

    # From a sweep folder, by write_results and the command line; a bad width is one error line, no files.
    folder = tmp_path / "sweep"
    _fake_run(
        folder, "coresac", "coresac", DYNAMIC, 0, 1, [1250, 2500, 3750], np.array([[1.0, 3.0], [4.0, 6.0], [8.0, 8.0]])
    )
    with pytest.raises(SystemExit) as exit_info:
        sweep_results.main([str(folder), "--window-steps", "-5"])
    assert exit_info.value.code == 2 and "--window-steps must be a positive" in capsys.readouterr().err
    assert not (folder / "results.csv").exists()
    sweep_results.main([str(folder), "--window-steps", "20000"])
    assert "windows.csv" in capsys.readouterr().out
    with open(folder / "windows.csv", newline="") as f:
        written = [(r["window_end"], r["n_evals"], r["mean"]) for r in csv.DictReader(f)]
    assert written == [("20000", "2", "3.500"), ("40000", "1", "8.000")]
    assert "| 0 (unfinished) | 3.5 | 8.0 |" in (folder / "windows.md").read_text()


def test_each_attempt_records_the_commit_the_precision_and_torchs_cpu_capability(tmp_path):
    import subprocess

    import torch as th

    from sb3_core.zoo.sweep_folder import Cell, Variant

    def record(variant: Variant) -> dict[str, str]:
        return sweep.machine_record(Cell(variant, DYNAMIC, 0, tmp_path))

    fp32 = record(Variant("coresac-fp32", "coresac", params=(("mixed_precision", "no"),)))
    bf16 = record(Variant("coresac-bf16", "coresac", params=(("mixed_precision", "bf16"),)))
    radsac = record(Variant("radsac", "radsac", params=(("mixed_precision", "bf16"),)))
    assert (fp32["precision"], bf16["precision"], radsac["precision"]) == ("fp32", "bf16", "fp32")
    # A config's entry counts too: coresac-cpu's door entries train in fp32 whatever the CPU has; -params wins over it.
    door = "Robosuite/door-panda-color-lighting-v0"
    in_config = sweep.machine_record(Cell(Variant("door", "coresac", conf="coresac-cpu"), door, 0, tmp_path))
    given = sweep.machine_record(
        Cell(
            Variant("door-bf16", "coresac", conf="coresac-cpu", params=(("mixed_precision", "bf16"),)),
            door,
            0,
            tmp_path,
        )
    )
    assert (in_config["precision"], given["precision"]) == ("fp32", "bf16")
    assert fp32["cpu_capability"] == th.backends.cpu.get_cpu_capability()
    root = Path(sweep.__file__).resolve().parents[2]
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True)
    expected = head.stdout.strip() if head.returncode == 0 else ""
    assert fp32["commit"].removesuffix("-dirty") == expected


def test_share_idle_cores_gives_a_grids_last_cells_the_cores_that_no_queued_cell_waits_for(tmp_path):
    from sb3_core.zoo.sweep_folder import Cell, Variant

    cells = [Cell(Variant("sac", "sac"), CLEAN, seed, tmp_path) for seed in range(3)]

    def written(cell: Cell) -> int:
        return int((cell.log_folder / sweep.UPDATE_THREADS_FILE).read_text())

    # More cells than cores: each keeps the one core it holds, also the queued one.
    assert sweep.share_idle_cores(cells, 2, 1) == dict.fromkeys(cells, 1)
    assert [written(c) for c in cells] == [1, 1, 1]
    # One cell left on two cores takes both; on three cores two cells split them, the first taking the odd one.
    assert sweep.share_idle_cores(cells[2:], 2, 1) == {cells[2]: 2} and written(cells[2]) == 2
    assert sweep.share_idle_cores(cells[:2], 3, 1) == {cells[0]: 2, cells[1]: 1}
    assert not list(tmp_path.rglob("*.partial"))


def _threads_run(tmp_path, seconds_per_update: dict[int, float], file_text: str, steps: int = 260):
    """SAC on Pendulum (20-step episodes, one update per step) with an UpdateThreadsCallback whose clock advances
    by ``seconds_per_update[threads]`` per update: the threads of each training phase and of each acting step."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_core.zoo.callbacks import UpdateThreadsCallback

    seen: dict[str, list[int]] = {"train": [], "act": []}
    clock = [0.0]

    class ThreadsSeenSAC(SAC):
        def train(self, gradient_steps: int, batch_size: int = 64) -> None:
            seen["train"].append(th.get_num_threads())
            clock[0] += seconds_per_update[th.get_num_threads()] * gradient_steps
            super().train(gradient_steps, batch_size)

    class ActingThreads(BaseCallback):
        def _on_step(self) -> bool:
            seen["act"].append(th.get_num_threads())
            return True

    threads_file = tmp_path / "update_threads"
    threads_file.write_text(file_text)
    callback = UpdateThreadsCallback(threads_file)
    callback._clock = lambda: clock[0]
    env = gym.make("Pendulum-v1", max_episode_steps=20)
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=10,
        train_freq=(1, "episode"),
        gradient_steps=-1,
        policy_kwargs={"net_arch": [8]},
        seed=0,
    )
    model.__class__ = ThreadsSeenSAC
    model.learn(steps, callback=[callback, ActingThreads()])
    return seen


def test_update_threads_callback_trains_with_the_granted_threads_while_faster_and_acts_with_the_runs_own(tmp_path):
    import torch as th

    before = th.get_num_threads()
    th.set_num_threads(1)
    try:
        # Two threads twice as fast: after one phase of each, every phase but the probes trains with two.
        seen = _threads_run(tmp_path, {1: 1.0, 2: 0.5}, "2\n")
        assert seen["train"][:2] == [1, 2] and seen["train"].count(2) >= len(seen["train"]) - 3
        assert set(seen["act"]) == {1}
        # Two threads slower (a busy "idle" core): only the probe phases use them.
        seen = _threads_run(tmp_path, {1: 1.0, 2: 9.6}, "2\n")
        assert seen["train"][:3] == [1, 2, 1] and seen["train"].count(2) <= 2 < len(seen["train"]) - 2
        # Unreadable: the updates keep the run's own threads.
        seen = _threads_run(tmp_path, {1: 1.0, 2: 0.5}, "not a number", steps=80)
        assert seen["train"] and set(seen["train"]) == {1}
    finally:
        th.set_num_threads(before)


def test_grid_order_envs_runs_every_variant_of_an_env_before_the_next_env(tmp_path):
    variants = [sweep.Variant("coresac", "coresac"), sweep.Variant("radsac", "radsac")]
    cells = sweep.make_cells(tmp_path, variants, [DYNAMIC, CLEAN], [0, 1], order="envs")
    assert [(c.env_id, c.variant.name, c.seed) for c in cells] == [
        (DYNAMIC, "coresac", 0),
        (DYNAMIC, "coresac", 1),
        (DYNAMIC, "radsac", 0),
        (DYNAMIC, "radsac", 1),
        (CLEAN, "coresac", 0),
        (CLEAN, "coresac", 1),
        (CLEAN, "radsac", 0),
        (CLEAN, "radsac", 1),
    ]
    assert [c.variant.name for c in sweep.make_cells(tmp_path, variants, [DYNAMIC], [0])] == ["coresac", "radsac"]
    with pytest.raises(sweep.SweepError, match="order: 'tasks'"):
        sweep.make_cells(tmp_path, variants, [DYNAMIC], [0], order="tasks")
