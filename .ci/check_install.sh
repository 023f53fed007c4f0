#!/usr/bin/env bash
# Install check: the README's two install commands, in order, in a fresh virtualenv (no system site packages).
#
# 1. pip install -e ".[zoo]"; save a tiny CoReSAC model (its zip pickles NumPy objects) and a replay buffer;
# 2. pip install -e ".[test]": it must only add packages, never change a version the zoo extra installed;
#    then load the model and the buffer, `pip check`, and exactly one OpenCV distribution;
# 3. either order: fresh resolutions of each extra alone (pip --dry-run --ignore-installed) must agree on every
#    package they share, and installing the zoo extra after the test extra must change nothing.
# Exits non-zero, naming the package, on any difference. Takes a few minutes (wheels come from pip's cache).
set -euo pipefail
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python -m venv "$work/venv"
py="$work/venv/bin/python"
pip_q() { "$py" -m pip --disable-pip-version-check -q "$@" 2>&1 | grep -v -e "^WARNING: Location" -e "^WARNING: Running pip as" || true; }

freeze() { "$py" -m pip --disable-pip-version-check list --format=json --exclude-editable 2>/dev/null; }

# The same torch as CI's (the CPU build), so the extras do not pull another one.
pip_q install torch==2.13.0
pip_q install -e ".[zoo]"
freeze > "$work/zoo.json"

cat > "$work/save_load.py" <<'EOF'
"""save DIR / load DIR: a tiny CoReSAC on a DCS ID, with its replay buffer."""
import sys

import gymnasium as gym
import numpy as np

import distracting_envs  # noqa: F401
from sb3_core import CoReSAC

mode, folder = sys.argv[1], sys.argv[2]
env = gym.make("DCS/cartpole-swingup-clean-v0", height=24, width=24, render_height=24, render_width=24,
               render_quality="fast")
if mode == "save":
    tiny = dict(net_arch=[8], decoder_sizes=[8], reward_sizes=[8], inverse_dynamics_sizes=[8],
                features_extractor_kwargs=dict(crop_size=20, feature_dim=8, cnn_channels=4, deterministic_dim=8,
                                               stochastic_dim=4, obs_mlp_sizes=[8], gru_mlp_sizes=[8],
                                               prior_sizes=[8], posterior_sizes=[8]))
    model = CoReSAC("CnnPolicy", env, buffer_size=200, learning_starts=10, batch_size=2, sequence_length=4,
                    policy_kwargs=tiny, seed=0)
    model.learn(20)  # collects one whole episode (train_freq is one episode)
    model.save(f"{folder}/model")
    model.save_replay_buffer(f"{folder}/buffer")
    with open(f"{folder}/counts.txt", "w") as f:
        f.write(f"{model.num_timesteps} {model.replay_buffer.size()}")
    print("saved with numpy", np.__version__)
else:
    model = CoReSAC.load(f"{folder}/model", env=env)
    model.load_replay_buffer(f"{folder}/buffer")
    with open(f"{folder}/counts.txt") as f:
        expected = tuple(int(n) for n in f.read().split())
    assert (model.num_timesteps, model.replay_buffer.size()) == expected, (model.num_timesteps, expected)
    print("loaded with numpy", np.__version__)
EOF
MUJOCO_GL=egl "$py" "$work/save_load.py" save "$work"

pip_q install -e ".[test]"
freeze > "$work/test.json"
MUJOCO_GL=egl "$py" "$work/save_load.py" load "$work"
"$py" -m pip --disable-pip-version-check check

# Fresh resolutions of each extra alone (nothing installed is taken into account).
for extra in zoo test; do
  pip_q install --dry-run --ignore-installed --report "$work/resolve-$extra.json" -e ".[$extra]"
done
# Installing the zoo extra again, after the test extra, must want nothing but the project itself.
pip_q install --dry-run --report "$work/again-zoo.json" -e ".[zoo]"

"$py" - "$work" <<'EOF'
import json
import sys
from pathlib import Path

work = Path(sys.argv[1])
OPENCV = {"opencv-python", "opencv-python-headless", "opencv-contrib-python", "opencv-contrib-python-headless"}


def installed(name):
    return {p["name"].lower(): p["version"] for p in json.loads((work / name).read_text())}


def resolved(name):
    return {i["metadata"]["name"].lower(): i["metadata"]["version"] for i in json.loads((work / name).read_text())["install"]}


errors = []
zoo, test = installed("zoo.json"), installed("test.json")
changed = {k: (v, test.get(k)) for k, v in zoo.items() if test.get(k) != v}
if changed:
    errors.append(f'pip install -e ".[test]" after ".[zoo]" changed {changed} (zoo version, test version)')
for label, packages in (("zoo then test", test), *((f"{x} alone", resolved(f"resolve-{x}.json")) for x in ("zoo", "test"))):
    found = sorted(OPENCV & set(packages))
    if len(found) != 1:
        errors.append(f"{label}: expected one OpenCV distribution, got {found}")
alone_zoo, alone_test = resolved("resolve-zoo.json"), resolved("resolve-test.json")
differ = {k: (v, alone_test[k]) for k, v in alone_zoo.items() if k in alone_test and alone_test[k] != v}
if differ:
    errors.append(f"the zoo and test extras resolve shared packages to different versions: {differ}")
again = sorted(set(resolved("again-zoo.json")) - {"distracting-envs-core"})
if again:
    errors.append(f'pip install -e ".[zoo]" after ".[test]" would install or change {again}')
if errors:
    print("install check FAILED:\n  " + "\n  ".join(errors))
    raise SystemExit(1)
print(f"install check passed: numpy {test['numpy']}, {found[0]} {test[found[0]]}, {len(test)} packages, either order")
EOF
