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
    # fp32 kernels differ in the last bit between CPU kinds (AVX2 against AVX-512: one ulp, 2.4e-7, in the
    # stochastic state). 1e-5 absolute holds that; a different sample (another torch seed) moves the same state by
    # about 2.6, and different weights move the action, so a real regression still fails.
    np.testing.assert_allclose(action, saved["action"], rtol=0, atol=1e-5)
    for i, part in enumerate(state):
        np.testing.assert_allclose(part, saved[f"state{i}"], rtol=0, atol=1e-5, err_msg=f"state part {i}")


def test_license_and_citation_files_match_the_package_metadata():
    import configparser

    import yaml

    root = Path(__file__).resolve().parents[1]
    metadata = configparser.ConfigParser()
    metadata.read(root / "setup.cfg")
    assert metadata["metadata"]["license"] == "MIT"
    assert (root / "LICENSE").read_text().startswith("MIT License")
    citation = yaml.safe_load((root / "CITATION.cff").read_text())
    assert citation["version"] == metadata["metadata"]["version"] and citation["license"] == "MIT"
    paper = citation["preferred-citation"]
    assert paper["title"].startswith("Robust Robotic Control from Pixels") and paper["authors"][0]["family-names"] == "Srivastava"
