"""The one-way layering: the algorithm (sb3_core) imports neither the training tools (sb3_core.zoo) nor the
environments; the environments import neither; and a model saved before the tools moved still loads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch as th

DATA = Path(__file__).parent / "data"


def _modules_after(code: str) -> set[str]:
    """Top-level module names imported by ``code`` in a fresh interpreter."""
    script = f"import sys, json\n{code}\nprint(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} | "
    script += "{m for m in sys.modules if m.startswith('sb3_core')})))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_the_algorithm_imports_torch_gymnasium_and_sb3_only() -> None:
    loaded = _modules_after("import sb3_core\nfrom sb3_core import CoReSAC, PAPER_EQUATIONS")
    assert {"torch", "gymnasium", "stable_baselines3"} <= loaded
    forbidden = {"rl_zoo3", "optuna", "matplotlib", "pandas", "ray", "distracting_envs", "dm_control", "robosuite"}
    assert not forbidden & loaded, forbidden & loaded
    assert not any(name.startswith("sb3_core.zoo") for name in loaded)


def test_the_environments_import_no_algorithm_or_tool() -> None:
    loaded = _modules_after("import distracting_envs, gymnasium as gym\ngym.make('DCS/cartpole-swingup-clean-v0')")
    assert not {"sb3_core", "stable_baselines3", "rl_zoo3", "torch"} & loaded


def test_a_model_saved_before_the_tools_moved_loads_and_acts_the_same() -> None:
    from sb3_core import CoReSAC

    model = CoReSAC.load(DATA / "coresac_tiny_before_layout.zip", device="cpu")
    saved = np.load(DATA / "coresac_tiny_before_layout_predict.npz")
    th.manual_seed(0)
    action, state = model.predict(saved["obs"], deterministic=True)
    assert np.array_equal(action, saved["action"])
    assert all(np.array_equal(part, saved[f"state{i}"]) for i, part in enumerate(state))
