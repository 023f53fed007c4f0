"""``learn(..., progress_bar=True)``'s bar for CoReSAC: SB3's, but its total grows to the steps really collected.

CoReSAC collects whole episodes (``train_freq=(1, "episode")``), so ``learn(300)`` on 500-step episodes ends at
step 500: SB3's bar, whose total is fixed at the start, ends at ``500/300``. This one ends at ``500/500``, and a
resumed run (``reset_num_timesteps=False``) shows its position in the run (``1126/12500``), not a count from 0.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


class GrowingProgressBarCallback(BaseCallback):
    """A rich progress bar of agent steps whose total is ``max(total_timesteps, steps collected)``.

    :param console: where to draw (default: rich's console on stdout).
    """

    def __init__(self, console: Any = None, verbose: int = 0):
        super().__init__(verbose)
        self.console = console
        self._progress: Any = None
        self._task: Any = None
        self._total = 0

    def _on_training_start(self) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

        # learn() has turned total_timesteps into the absolute target (it includes a resumed run's steps).
        self._total = int(self.locals["total_timesteps"])
        self._progress = Progress(
            BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=self.console
        )
        self._task = self._progress.add_task("agent steps", total=self._total, completed=self.model.num_timesteps)
        self._progress.start()

    def _on_step(self) -> bool:
        steps = self.model.num_timesteps
        self._progress.update(self._task, completed=steps, total=max(self._total, steps))
        return True

    def _on_training_end(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
