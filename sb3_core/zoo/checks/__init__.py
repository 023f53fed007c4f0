"""Checks and probes of trained models and finished grids: each measures what a sweep's results alone do not say.

``python -m sb3_core.zoo.checks.NAME`` runs one of them:

* ``split_check``: each final model on the training and validation video split and on the other setting of its
  task, beside a uniform-random floor;
* ``latent_probe``: a linear probe of the task state from each final model's features, on training and held-out
  backgrounds;
* ``action_check``: how each final policy acts (does it look, or play one action whatever it sees), with the
  constant-action floor;
* ``floors``: what learning nothing scores on each task (uniform random and the best constant action);
* ``loss_check``: the world-model losses and evaluation return of a few runs side by side.

The first three append to a CSV through :mod:`sb3_core.zoo.checks.appended_csv`, so an interrupted check continues.
Throughput is measured by the scripts under ``benchmarks/``, not here.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def results_parser(description: str) -> argparse.ArgumentParser:
    """The arguments of every check of a finished grid: its ``results.csv`` and the folder its run folders are in.

    :param description: the check's one-line description (its module docstring's first paragraph).
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("results", type=Path, help="a sweep's results.csv (sb3_core.zoo.sweep_results)")
    parser.add_argument(
        "--sweep-folder",
        type=Path,
        default=None,
        help="the folder its run_dir values are relative to (default: the results file's folder)",
    )
    return parser
