"""``-P``'s progress display counts CoReSAC's updates, and its time estimate includes them."""

from __future__ import annotations

import io

import gymnasium as gym
import pytest
from rich.console import Console

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from sb3_core.zoo.progress_display import TrainingProgressCallback, estimate_remaining, expected_updates
from test_zoo_toy_env import TOY_ID, one_torch_thread  # noqa: F401  (fixture)
from train_runs import TINY


def _model(**overrides):
    from stable_baselines3.common.monitor import Monitor

    from sb3_core import CoReSAC

    kwargs = {k: v for k, v in TINY["coresac"].items() if k != "env_kwargs"}
    env = Monitor(gym.make(TOY_ID, **TINY["coresac"]["env_kwargs"], episode_length=10))
    return CoReSAC(env=env, seed=0, **{**kwargs, "learning_starts": 20, "update_ratio": 0.5, **overrides})


def test_estimate_adds_steps_and_updates_at_their_own_rates():
    # 100 steps at 0.1 s plus 50 updates at 2 s: the updates dominate, as on a CPU.
    assert estimate_remaining(100, 0.1, 50, 2.0) == pytest.approx(110.0)
    assert estimate_remaining(100, 0.1, 50, None) is None  # no update timed yet: no made-up figure
    assert estimate_remaining(100, 0.1, 0, None) == pytest.approx(10.0)


def test_expected_updates_follow_the_update_ratio():
    model = _model()
    assert expected_updates(model, 100) == 40  # 0.5 x (100 - 20 warm-up steps)


def test_progress_counts_every_update_and_shows_an_estimate_with_them():
    model = _model()
    out = io.StringIO()
    callback = TrainingProgressCallback(console=Console(file=out, width=120, force_terminal=False))
    model.learn(60, callback=callback)
    assert callback.updates_done == model._n_updates > 0
    assert callback.updates_total == expected_updates(model, 60)
    assert model.update_observers == []  # cleared at the end, so the model never refers to the display
    assert callback.update_seconds > 0
    text = out.getvalue()
    assert "agent steps" in text and "updates" in text and "s/update" in text and "(steps + updates)" in text
    # The first line says which compute path the run took: CPU kind, threads and the encoder's precision.
    import torch as th

    first = text.splitlines()[0]
    assert first.startswith("CoReSAC: device cpu, CPU capability " + th.backends.cpu.get_cpu_capability())
    assert "mixed_precision='auto'" in first and ("fp32" in first or "bf16" in first)


def test_the_start_up_line_is_one_line_and_does_not_repeat_the_precision(capsys):
    """As ``train`` builds it (``verbose=1``), CoReSAC prints why it trains in its precision; the display's line
    then names the precision once more, not the reason, and stays one line on an 80-column console."""
    import torch as th

    model = _model(verbose=1)
    built = capsys.readouterr().out
    assert built.count("mixed_precision='auto'") == 1
    out = io.StringIO()
    model.learn(30, callback=TrainingProgressCallback(console=Console(file=out, width=80, force_terminal=False)))
    first = out.getvalue().splitlines()[0]
    precision = {"no": "fp32", "bf16": "bf16"}[model.encoder_precision]
    threads = th.get_num_threads()
    capability = th.backends.cpu.get_cpu_capability()
    expected = f"CoReSAC: device cpu, CPU capability {capability}, {threads} torch thread{'s' * (threads != 1)}"
    assert first == f"{expected}, encoder {precision}"
    # Without the model's own line (verbose=0) the reason is on the display's, still one line however long.
    model = _model()
    out = io.StringIO()
    model.learn(30, callback=TrainingProgressCallback(console=Console(file=out, width=40, force_terminal=False)))
    assert out.getvalue().splitlines()[0] == f"{expected}; {model.precision_reason}"


def test_progress_estimate_during_updates_grows_with_the_update_time():
    """Mid-phase, the estimate counts the time spent in the running phase, so it does not freeze."""
    model = _model()
    estimates = []
    callback = TrainingProgressCallback(console=Console(file=io.StringIO(), force_terminal=False))
    original = callback._on_update

    def spy(report) -> None:
        original(report)
        estimates.append(callback.seconds_left(in_phase=True))

    callback._on_update = spy  # type: ignore[method-assign]
    model.learn(40, callback=callback)
    assert len(estimates) == model._n_updates and all(e is not None and e >= 0 for e in estimates)


def test_the_steps_total_grows_to_the_count_episodic_collection_reaches(capsys):
    """``learn(25)`` on 10-step episodes ends at step 30 (the episode is finished): both bars end at 30/30."""
    model = _model(learning_starts=100)  # no updates: the step count is under test
    out = io.StringIO()
    model.learn(25, callback=TrainingProgressCallback(console=Console(file=out, width=120, force_terminal=False)))
    assert model.num_timesteps == 30
    assert "30/30" in out.getvalue() and "30/25" not in out.getvalue()

    # learn(progress_bar=True), SB3's option, continuing the same run: its position, then the grown total.
    capsys.readouterr()
    model.learn(15, reset_num_timesteps=False, progress_bar=True)  # SB3: 15 more, to 45
    assert model.num_timesteps == 50
    text = capsys.readouterr().out
    assert "50/50" in text and "50/45" not in text and "20/15" not in text


def test_progress_writes_plain_lines_when_the_output_is_not_a_terminal(capsys):
    """-P into a log file: the bars draw nothing there, so a line of steps, updates and ETA is printed instead."""
    import io

    from rich.console import Console

    from pixel_toy_envs import CuePixelEnv, tiny_kwargs
    from sb3_core import CoReSAC
    from sb3_core.zoo.progress_display import TrainingProgressCallback

    model = CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(buffer_size=200))
    log = Console(file=io.StringIO(), force_terminal=False)
    model.learn(100, callback=TrainingProgressCallback(console=log, line_interval=0.0))
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("progress: ")]
    steps, updates = model.num_timesteps, model._n_updates
    assert len(lines) >= 3 and lines[-1].startswith(
        f"progress: agent steps {steps}/{steps} (100.0%), updates {updates}/{updates} ("
    )
