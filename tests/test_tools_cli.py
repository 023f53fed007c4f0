"""The acting tools: thread count option and default, evaluate's progress, enjoy's window, video labels, plot."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo import enjoy, evaluate, plot, video
from test_envs_human import xvfb
from test_zoo_toy_env import TOY_ID
from test_zoo_train import EPISODE, TINY_SAC
from train_runs import NAME, environ, no_update_conf, toy_argv, train_output, train_toy


@pytest.fixture(scope="module")
def sac_logs(tmp_path_factory) -> Path:
    run = train_toy(tmp_path_factory.mktemp("sac"), "sac", {**TINY_SAC, "n_timesteps": 120, "eval_freq": 120})
    return run.parent.parent  # the -f folder


@pytest.fixture
def restore_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


# ------------------------------------------------------------------------------------------------ threads
@pytest.mark.parametrize("threads, expected", [([], 1), (["--num-threads", "2"], 2)])
def test_evaluate_and_video_act_with_one_thread_unless_told(sac_logs, tmp_path, restore_threads, threads, expected):
    torch.set_num_threads(2 if expected == 1 else 1)
    evaluate.run(["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "-n", "1", "--no-progress", *threads])
    assert torch.get_num_threads() == expected
    torch.set_num_threads(2 if expected == 1 else 1)
    video.run(
        ["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "-o", str(tmp_path / "v.gif"), "-n", "2", *threads]
    )
    assert torch.get_num_threads() == expected


def test_enjoy_acts_with_one_thread_by_default(sac_logs, restore_threads, capsys):
    torch.set_num_threads(2)
    enjoy.main(["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "--exp-id", "1", "--no-render", "-n", "5"])
    assert torch.get_num_threads() == 1
    enjoy.main(["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "--no-render", "-n", "5", "--num-threads", "2"])
    assert torch.get_num_threads() == 2
    capsys.readouterr()


# ------------------------------------------------------------------------------------------------ evaluate
def test_evaluate_shows_progress_with_the_running_mean(sac_logs, capsys):
    evaluate.run(["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "-n", "3"])
    err = capsys.readouterr().err
    assert "evaluate" in err and "3/3" in err and "mean" in err and "episode" in err


# ------------------------------------------------------------------------------------------------ enjoy
def _enjoy_command(logs: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_core.zoo.enjoy",
        "--algo",
        "sac",
        "--env",
        TOY_ID,
        "-f",
        str(logs),
        "--exp-id",
        "1",
        "-n",
        str(2 * EPISODE),
        "--gym-packages",
        "test_zoo_toy_env",
        *extra,
    ]


def test_enjoy_without_a_display_says_so_in_one_line(sac_logs):
    headless = {k: v for k, v in environ().items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    result = subprocess.run(_enjoy_command(sac_logs), env=headless, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert lines[-1].startswith("sb3_core.zoo.enjoy: error: ") and "DISPLAY is not set" in lines[-1]
    assert "--no-render" in lines[-1] and "xvfb-run" in lines[-1]


@pytest.fixture(scope="module")
def xvfb_display():
    """A virtual X display on a free number (.ci/run installs Xvfb; enjoy's window must open there)."""
    with xvfb() as display:
        yield display


def test_enjoy_shows_the_episode_in_a_window(sac_logs, xvfb_display):
    shown = {**environ(), "DISPLAY": xvfb_display}
    result = subprocess.run(_enjoy_command(sac_logs), env=shown, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.count(f"Episode Length {EPISODE}") == 2


# ------------------------------------------------------------------------------------------------ video
def test_video_labels_have_a_dark_outline_on_any_background():
    green = np.zeros((64, 64, 3), np.uint8)
    green[..., 1] = 200
    frame = video.compose(green, green.copy(), None, None)
    label = frame[2:20, 2:80]  # the "camera" label's box
    dark = (label.max(axis=2) < 60).sum()
    yellow = ((label[..., 0] > 200) & (label[..., 1] > 200) & (label[..., 2] < 80)).sum()
    assert yellow > 20 and dark > 20, (yellow, dark)


# ------------------------------------------------------------------------------------------------ plot
def _fake_run(root: Path, k: int, seed: int | None, steps: list[int], offset: float = 0.0) -> Path:
    run = root / "coresac" / f"DCS-cartpole-swingup-clean-v0_{k}"
    params = run / "DCS-cartpole-swingup-clean-v0"
    params.mkdir(parents=True)
    results = np.array([[1.0 + offset + i, 3.0 + offset + i] for i in range(len(steps))])
    np.savez(run / "evaluations.npz", timesteps=np.array(steps), results=results, ep_lengths=np.ones_like(results))
    if seed is not None:
        (params / "args.yml").write_text(yaml.safe_dump({"seed": seed, "env": "DCS/cartpole-swingup-clean-v0"}))
    return run


def test_plot_counts_distinct_seeds_not_runs(tmp_path):
    same = [plot.load_run(_fake_run(tmp_path / "a", k, 0, [100, 200])) for k in (1, 2)]
    assert plot.aggregate(same, "x").legend == "x (2 runs, 1 seed)"
    distinct = [plot.load_run(_fake_run(tmp_path / "b", k, k, [100, 200])) for k in (1, 2)]
    assert plot.aggregate(distinct, "x").legend == "x (2 seeds)"
    unknown = [plot.load_run(_fake_run(tmp_path / "c", k, None, [100, 200])) for k in (1, 2)]
    assert plot.aggregate(unknown, "x").legend == "x (2 runs)"


def test_plot_does_not_extrapolate_a_run_evaluated_once(tmp_path):
    full = plot.load_run(_fake_run(tmp_path, 1, 1, [500, 1000, 1500]))
    once = plot.load_run(_fake_run(tmp_path, 2, 2, [1500]))
    curve = plot.aggregate([full, once], "x")
    assert list(curve.env_steps) == [1500 * 8]  # only where both runs were evaluated (cartpole repeats 8 times)


def test_plot_skips_folders_without_evaluations_with_a_note(tmp_path, capsys):
    run = _fake_run(tmp_path, 1, 1, [100, 200])
    stopped = tmp_path / "coresac" / "DCS-cartpole-swingup-clean-v0_2"
    stopped.mkdir()
    out = plot.run([str(run), str(stopped), "-o", str(tmp_path / "c.png")])
    assert out.is_file()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "skipping" in err[0] and str(stopped) in err[0]


@pytest.fixture
def saved_figures(monkeypatch) -> list:
    """Every matplotlib figure saved during the test, kept open for inspection."""
    import matplotlib.figure

    drawn = []
    save = matplotlib.figure.Figure.savefig

    def keep_and_save(fig, *args, **kwargs):
        drawn.append(fig)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep_and_save)
    return drawn


def test_plot_draws_each_reference_as_a_labelled_horizontal_line(tmp_path, saved_figures):
    run = _fake_run(tmp_path, 1, 1, [100, 200])
    plot.run([str(run), "-o", str(tmp_path / "c.png"), "--reference", "random=119.4", "best constant = 175.9"])
    (ax,) = saved_figures[0].axes
    flat = {line.get_label(): set(line.get_ydata()) for line in ax.get_lines() if len(set(line.get_ydata())) == 1}
    assert flat == {"random (119.4)": {119.4}, "best constant (175.9)": {175.9}}
    assert [t.get_text() for t in ax.get_legend().get_texts()][-2:] == ["random (119.4)", "best constant (175.9)"]
    # The flag repeated gives every line too (argparse's nargs alone kept only the last flag's values).
    saved_figures.clear()
    plot.run([str(run), "-o", str(tmp_path / "d.png"), "--reference", "random=119.4", "--reference", "best=175.9"])
    (ax,) = saved_figures[0].axes
    assert {line.get_label() for line in ax.get_lines()} >= {"random (119.4)", "best (175.9)"}


def test_plot_draws_every_reference_however_many(tmp_path, saved_figures):
    references = [(f"floor {k}", float(k)) for k in range(15)]
    run = plot.load_run(_fake_run(tmp_path, 1, 1, [100, 200]))
    plot.plot([plot.aggregate([run], "x")], tmp_path / "c.png", references=references)
    labels = [line.get_label() for line in saved_figures[0].axes[0].get_lines()]
    assert labels[1:] == [f"floor {k} ({k:g})" for k in range(15)]


@pytest.mark.parametrize("text", ["119.4", "random=", "=3", "random=abc", "random=nan"])
def test_plot_rejects_a_reference_that_is_not_label_equals_number(tmp_path, text, capsys):
    run = _fake_run(tmp_path, 1, 1, [100, 200])
    with pytest.raises(SystemExit):
        plot.run([str(run), "-o", str(tmp_path / "c.png"), "--reference", text])
    assert "expected LABEL=VALUE" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------ plot: resumed runs
def _part(root: Path, k: int, seed: int, steps: list[int], means: list[float], trained_agent: str | None) -> Path:
    """A run folder as train writes it: args.yml with the seed and rl_zoo3's ``trained_agent`` (the ``-i``)."""
    run = root / "coresac" / f"DCS-cartpole-swingup-clean-v0_{k}"
    (run / "DCS-cartpole-swingup-clean-v0").mkdir(parents=True)
    results = np.array([[m - 1.0, m + 1.0] for m in means])
    np.savez(run / "evaluations.npz", timesteps=np.array(steps), results=results, ep_lengths=np.ones_like(results))
    args = {"seed": seed, "env": "DCS/cartpole-swingup-clean-v0", "algo": "coresac"}
    if trained_agent is not None:
        args["trained_agent"] = trained_agent
    (run / "DCS-cartpole-swingup-clean-v0" / "args.yml").write_text(yaml.safe_dump(args))
    return run


def _plotted(tmp_path: Path, runs: list[Path], capsys) -> tuple[str, list[str]]:
    csv_path = tmp_path / "curve.csv"
    plot.run([*map(str, runs), "-o", str(tmp_path / "c.png"), "--csv", str(csv_path)])
    legend = capsys.readouterr().out.splitlines()[0]
    return legend, csv_path.read_bytes().decode().split("\n")


def test_plot_joins_a_stopped_run_and_its_continuation_into_one_curve(tmp_path, capsys):
    # Stopped at its checkpoint at 1250 agent steps after evaluating at 1875; resumed from 1250 with a fresh seed
    # (as train did then), its evaluations.npz continuing the first one's up to 1250.
    first = _part(tmp_path, 1, 7, [625, 1250, 1875], [10.0, 20.0, 99.0], "")
    second = _part(
        tmp_path,
        2,
        860102570,
        [625, 1250, 1875, 2500],
        [10.0, 20.0, 30.0, 40.0],
        str(first / "rl_model_1250_steps.zip"),
    )
    legend, lines = _plotted(tmp_path, [first, second], capsys)
    # One seed, the whole curve (cartpole: 8 environment steps per agent step), the first part's 99 after its
    # checkpoint replaced by the continuation's 30.
    assert legend.startswith("coresac DCS/cartpole-swingup-clean-v0 (1 seed): last at 20000 env steps: 40.0")
    # One run: the band is the standard error over each evaluation's two episodes (m - 1, m + 1): sqrt(2)/sqrt(2).
    assert [line.split(",")[1:4] for line in lines[1:-1]] == [
        ["5000", "10.00", "1.00"],
        ["10000", "20.00", "1.00"],
        ["15000", "30.00", "1.00"],
        ["20000", "40.00", "1.00"],
    ]
    assert lines[-1] == "" and not any(line.endswith("\r") for line in lines)  # LF, not the csv module's CRLF


def test_plot_joins_parts_named_by_a_relative_path_and_keeps_other_seeds_apart(tmp_path, capsys):
    logs = tmp_path / "logs"
    first = _part(logs, 1, 7, [625, 1250], [10.0, 20.0], "")
    # -i as the user typed it, relative to the directory train ran in (not this one).
    second = _part(
        logs,
        2,
        7,
        [625, 1250, 1875],
        [10.0, 20.0, 30.0],
        "logs/coresac/DCS-cartpole-swingup-clean-v0_1/rl_model_1250_steps.zip",
    )
    other = _part(logs, 3, 8, [625, 1250, 1875], [0.0, 2.0, 4.0], "")
    legend, lines = _plotted(tmp_path, [first, second, other], capsys)
    assert legend.startswith("coresac DCS/cartpole-swingup-clean-v0 (2 seeds): last at 15000 env steps: 17.0")


def test_plot_joins_parts_without_a_record_by_seed_and_steps_that_do_not_overlap(tmp_path, capsys):
    # Folders from a tool that records no -i: the same seed, and the second's evaluations start after the first's.
    first = _part(tmp_path, 1, 3, [100, 200], [1.0, 2.0], None)
    second = _part(tmp_path, 2, 3, [300, 400], [3.0, 4.0], None)
    legend, lines = _plotted(tmp_path, [first, second], capsys)
    assert legend.startswith("coresac DCS/cartpole-swingup-clean-v0 (1 seed): last at 3200 env steps: 4.0")
    assert len(lines) == 1 + 4 + 1


def test_plot_says_when_a_run_not_yet_evaluated_will_be(tmp_path, capsys):
    run = _fake_run(tmp_path, 1, 1, [100, 200])
    started = tmp_path / "coresac" / "DCS-cartpole-swingup-clean-v0_2"
    (started / "DCS-cartpole-swingup-clean-v0").mkdir(parents=True)
    (started / "DCS-cartpole-swingup-clean-v0" / "args.yml").write_text(yaml.safe_dump({"eval_freq": 1250}))
    (started / "progress.csv").write_text("time/fps,time/total_timesteps\n3,300\n3,600\n")
    never = tmp_path / "coresac" / "DCS-cartpole-swingup-clean-v0_3"
    (never / "DCS-cartpole-swingup-clean-v0").mkdir(parents=True)
    (never / "DCS-cartpole-swingup-clean-v0" / "args.yml").write_text(yaml.safe_dump({"eval_freq": -1}))
    plot.run([str(run), str(started), str(never), "-o", str(tmp_path / "c.png")])
    first, second = capsys.readouterr().err.strip().splitlines()
    assert str(started) in first and "--eval-freq" not in first
    assert "no evaluation has happened yet" in first and "agent step 600" in first
    assert "evaluates every 1250 agent steps" in first and "its first evaluation is due at agent step 1250" in first
    assert str(never) in second and "does not evaluate (train with --eval-freq > 0)" in second


def test_plot_on_a_folder_that_does_not_exist_is_one_line_saying_so(tmp_path, capsys):
    """A shell pattern that matched nothing reaches plot as typed: one line that says no such folder exists, not a
    note about evaluation frequency and argparse's usage."""
    pattern = str(tmp_path / "coresac" / "nothing_*")
    with pytest.raises(SystemExit) as exc:
        plot.run([pattern, "-o", str(tmp_path / "x.png")])
    assert exc.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert (
        line
        == f"sb3_core.zoo.plot: error: {pattern}: no such run folder or evaluations.npz (no folder matches this pattern)"
    )
    # Beside a real run, a missing one is skipped with the same reason.
    run = _fake_run(tmp_path, 1, 1, [100, 200])
    plot.run([str(run), str(tmp_path / "typo_1"), "-o", str(tmp_path / "c.png")])
    assert f"skipping {tmp_path / 'typo_1'}: no such run folder or evaluations.npz" in capsys.readouterr().err


def test_plot_says_when_a_continuation_not_yet_evaluated_will_be(tmp_path, capsys):
    # Resumed at 1500 and stopped before it logged a step: its next evaluation is at 1650, not the first at 150.
    run = _fake_run(tmp_path, 1, 1, [150, 300])
    resumed = tmp_path / "coresac" / "DCS-cartpole-swingup-clean-v0_2"
    (resumed / "DCS-cartpole-swingup-clean-v0").mkdir(parents=True)
    (resumed / "DCS-cartpole-swingup-clean-v0" / "args.yml").write_text(
        yaml.safe_dump({"eval_freq": 150, "resume_step": 1500, "continues_run": "../DCS-cartpole-swingup-clean-v0_1"})
    )
    plot.run([str(run), str(resumed), "-o", str(tmp_path / "c.png")])
    line = capsys.readouterr().err.strip().splitlines()[0]
    assert str(resumed) in line and "the run is at agent step 1500" in line, line
    assert "its next evaluation is due at agent step 1650" in line, line


def test_plot_joins_parts_by_the_continuation_record_train_writes(tmp_path, capsys):
    # sb3_core.zoo.train now keeps the seed and records the folder continued (relative) and the step resumed from.
    first = _part(tmp_path, 1, 7, [625, 1250, 1875], [10.0, 20.0, 99.0], "")
    second = _part(tmp_path, 2, 7, [625, 1250, 1875], [10.0, 20.0, 30.0], "")
    args = second / "DCS-cartpole-swingup-clean-v0" / "args.yml"
    record = yaml.safe_load(args.read_text())
    args.write_text(
        yaml.safe_dump(
            {
                **record,
                "continues_run": f"../{first.name}",
                "resume_step": 1250,
                "trained_agent": "/elsewhere/rl_model_1250_steps.zip",
            }
        )
    )
    legend, lines = _plotted(tmp_path, [first, second], capsys)
    assert legend.startswith("coresac DCS/cartpole-swingup-clean-v0 (1 seed): last at 15000 env steps: 30.0")


def test_video_shows_progress_with_the_return_so_far(sac_logs, tmp_path, capsys):
    video.run(["--algo", "sac", "--env", TOY_ID, "-f", str(sac_logs), "-o", str(tmp_path / "v.gif"), "-n", "4"])
    err = capsys.readouterr().err
    assert "video" in err and "4/4" in err and "step" in err and "return" in err
    video.run(
        [
            "--algo",
            "sac",
            "--env",
            TOY_ID,
            "-f",
            str(sac_logs),
            "-o",
            str(tmp_path / "w.gif"),
            "-n",
            "4",
            "--no-progress",
        ]
    )
    assert "4/4" not in capsys.readouterr().err


def test_evaluate_with_the_same_seed_gives_the_same_returns(tmp_path):
    """CoReSAC's deterministic actions still follow a sampled posterior: evaluate seeds torch too, not only the env."""
    import gymnasium as gym

    from pixel_toy_envs import tiny_kwargs
    from sb3_core import CoReSAC

    path = tmp_path / "coresac.zip"
    # Untrained, so its actions depend on the posterior sample; saved without a seed, so that load (which reseeds
    # torch with the saved seed) leaves torch unseeded, as for any model made without one.
    CoReSAC("CnnPolicy", gym.make(TOY_ID), **tiny_kwargs(buffer_size=64, seed=None)).save(path)
    argv = ["--algo", "coresac", "--env", TOY_ID, "--model", str(path), "-n", "2", "--no-progress", "--seed", "3"]
    first, second = evaluate.run(argv), evaluate.run(argv)
    assert second["returns"] == pytest.approx(first["returns"], abs=1e-6)
    other = evaluate.run([*argv[:-1], "4"])
    assert other["returns"] != pytest.approx(first["returns"], abs=1e-3)  # the seed matters: the check can fail


def test_plot_draws_a_real_extended_run_as_one_seed_and_one_curve(tmp_path, capsys):
    """The README's path: train, extend the finished run with -i, then plot RUN_*."""
    conf = no_update_conf(tmp_path, n_timesteps=60, eval_freq=20, save_freq=40)
    logs = tmp_path / "logs"
    argv = toy_argv("coresac", logs)
    train_output(capsys, [*argv, "-conf", str(conf), "--seed", "7"])
    train_output(capsys, [*argv, "-i", str(logs / "coresac" / f"{NAME}_1" / f"{NAME}.zip"), "-n", "100"])
    runs = sorted((logs / "coresac").glob(f"{NAME}_*"))
    assert len(runs) == 2
    legend, lines = _plotted(tmp_path, runs, capsys)
    assert legend.startswith(f"coresac {TOY_ID} (1 seed): last at 100 env steps")  # the toy env repeats no action
    assert [line.split(",")[1] for line in lines[1:-1]] == ["20", "40", "60", "80", "100"]


def test_plot_leaves_out_an_abandoned_continuation_and_a_truncated_curve(tmp_path, capsys):
    """A continuation killed before its first checkpoint, the run resumed from the same folder again: plot draws
    one run (the chain that goes on), not three; a truncated evaluations.npz is skipped with a note, not a crash."""
    first = _part(tmp_path, 1, 5, [1000, 2000], [1.0, 2.0], None)
    dead = _part(tmp_path, 2, 5, [1000, 2000, 3000], [1.0, 2.0, 9.0], str(first / "rl_model_2000_steps.zip"))
    live = _part(tmp_path, 3, 5, [1000, 2000, 3000, 4000], [1.0, 2.0, 3.0, 4.0], str(first / "rl_model_2000_steps.zip"))
    plot.run([str(first), str(dead), str(live), "-o", str(tmp_path / "c.png"), "--csv", str(tmp_path / "c.csv")])
    captured = capsys.readouterr()
    assert "(1 seed)" in captured.out.splitlines()[0], captured.out
    assert f"{dead} is an abandoned continuation of {first}" in captured.err
    assert "32000" in (tmp_path / "c.csv").read_text()  # the live chain to its last step (4000 agent steps x 8)
    npz = live / "evaluations.npz"
    npz.write_bytes(npz.read_bytes()[:40])  # cut off mid-write
    plot.run([str(first), str(dead), str(live), "-o", str(tmp_path / "c.png")])
    captured = capsys.readouterr()
    assert "cannot be read" in captured.out + captured.err


def _results_file(tmp_path, rows):
    import csv as csv_module

    from sb3_core.zoo.sweep_folder import OPTIONAL_RESULT_COLUMNS, RESULT_COLUMNS

    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as f:
        writer = csv_module.DictWriter(f, fieldnames=RESULT_COLUMNS + OPTIONAL_RESULT_COLUMNS)
        writer.writeheader()
        for variant, env, seed, step, mean, success in rows:
            writer.writerow(
                {
                    "algo": variant,
                    "variant": variant,
                    "env": env,
                    "seed": seed,
                    "env_steps": step,
                    "agent_steps": step,
                    "mean_return": mean,
                    "std_return": 1.0,
                    "n_episodes": 10,
                    "finished": "True",
                    "run_dir": "x",
                    "success_rate": success,
                }
            )
    return path


def test_plot_by_env_draws_a_panel_per_env_with_its_own_floors_and_the_anchor_in_each(tmp_path, saved_figures):
    cheetah, walker = "DCS/cheetah-run-dynamic-medium-v0", "DCS/walker-walk-dynamic-medium-v0"
    results = _results_file(
        tmp_path,
        [
            ("coresac", cheetah, 0, 10_000, 5.0, ""),
            ("coresac", cheetah, 1, 10_000, 7.0, ""),
            ("radsac", cheetah, 0, 10_000, 1.0, ""),
            ("coresac", walker, 0, 10_000, 30.0, ""),
        ],
    )
    floors = tmp_path / "floors.csv"
    floors.write_text(
        f"env,floor,policy,n_episodes,mean,stderr\n{cheetah},uniform random,random,20,13.4,1.1\n"
        f"{walker},uniform random,random,20,41.4,1.9\n{walker},best constant,constant +1.00,20,32.3,3.9\n"
    )
    anchor = tmp_path / "anchor.csv"
    anchor.write_text("env_steps,mean\n0,0\n10000,20\n")
    plot.run(
        [
            str(results),
            "--by-env",
            "--floors",
            str(floors),
            "--anchor",
            f"published={anchor}",
            "-o",
            str(tmp_path / "p.png"),
        ]
    )
    axes = [ax for ax in saved_figures[0].axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == [cheetah, walker]
    labels = [{line.get_label() for line in ax.get_lines()} for ax in axes]
    assert labels[0] == {"coresac (2 seeds)", "radsac (1 seed)", "published", "uniform random (13.4)"}
    assert labels[1] == {"coresac (1 seed)", "published", "uniform random (41.4)", "best constant (32.3)"}
    coresac = next(line for line in axes[0].get_lines() if line.get_label() == "coresac (2 seeds)")
    assert list(coresac.get_ydata()) == [6.0]


def test_plot_by_env_success_rate_and_its_errors(tmp_path, saved_figures, capsys):
    door = "Robosuite/door-panda-color-lighting-v0"
    results = _results_file(
        tmp_path,
        [
            ("coresac", door, 0, 20_000, 3.0, "0.0"),
            ("coresac", door, 0, 40_000, 90.0, "0.3"),
            ("coresac", "DCS/cheetah-run-dynamic-medium-v0", 0, 10_000, 5.0, ""),
        ],
    )
    plot.run([str(results), "--metric", "success_rate", "-o", str(tmp_path / "s.png")])
    (ax,) = [ax for ax in saved_figures[0].axes if ax.get_visible()]  # cheetah reports no success: no panel
    (line,) = ax.get_lines()
    assert ax.get_title() == door and list(line.get_ydata()) == [0.0, 0.3]
    # One seed: the band is the binomial spread over the 10 episodes, sqrt(p (1 - p) n / (n - 1)) / sqrt(n).
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert max(band) == pytest.approx(0.3 + math.sqrt(0.3 * 0.7 / 9), rel=1e-6)
    # The floors drawn on a success panel are the floors' success rates, not their returns; DCS rows have none.
    floors = tmp_path / "floors.csv"
    floors.write_text(
        "env,floor,policy,n_episodes,mean,stderr,success_rate\n"
        f"{door},uniform random,random,10,12.5,1.0,0.100\n{door},best constant,constant +0.25,10,30.0,2.0,\n"
    )
    plot.run([str(results), "--metric", "success_rate", "--floors", str(floors), "-o", str(tmp_path / "f.png")])
    (ax,) = [ax for ax in saved_figures[1].axes if ax.get_visible()]
    floor_lines = [line for line in ax.get_lines() if "random" in str(line.get_label())]
    assert [line.get_label() for line in floor_lines] == ["uniform random (0.1)"]
    assert list(floor_lines[0].get_ydata()) == [0.1, 0.1]
    floors.write_text(f"env,floor,policy,n_episodes,mean,stderr\n{door},uniform random,random,10,12.5,1.0\n")
    with pytest.raises(SystemExit):
        plot.run([str(results), "--metric", "success_rate", "--floors", str(floors), "-o", str(tmp_path / "g.png")])
    assert "missing columns: success_rate" in capsys.readouterr().err
    for argv, message in (
        (["--by-env", str(tmp_path / "run_folder")], "give that one file"),
        ([str(results), "--by-env", "--reference", "r=1"], "--floors CSV"),
        ([str(results), "--anchor", "nolabel"], "expected LABEL=CSV"),
    ):
        with pytest.raises(SystemExit):
            plot.run(argv)
        assert message in capsys.readouterr().err
