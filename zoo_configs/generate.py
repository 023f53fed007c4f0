"""Generate the packaged rl_zoo3 configs from the env registry, the CoRe paper's tables and the constructors' defaults.

    python -m zoo_configs.generate           # rewrite every packaged YAML file next to this file
    python -m zoo_configs.generate --check   # exit 1 if a shipped file differs from the generated text

Every entry comes from ``distracting_envs.registry.all_envs()`` (the IDs and their families),
``distracting_envs.dcs.tasks.TASKS`` (action repeats, through ``sb3_core.zoo.protocol.action_repeat``) and
``sb3_core.zoo.protocol`` (budgets, evaluation), so the configs cannot drift from the registry. Updates are per agent
step (``gradient_steps: -1`` with ``update_ratio``), so no episode length is needed.

The defaults are the constructors': an entry holds only what differs from the signature of ``CoReSAC.__init__``
(``RADSAC``'s, SB3 ``SAC``'s for the baselines; the policy's and its features extractor's inside ``policy_kwargs``),
plus ``policy`` and the keys that are no constructor argument (budget, schedule, observation pipeline, evaluation).
The tables below hold only such values; :func:`sb3_core.zoo.defaults.without_defaults` drops any that a table
repeats, and :meth:`ConfigSpec.hyperparameters` is what an entry means, the defaults filled in.

The YAML uses one anchor per algorithm and family and one per task; each env ID is an alias of its task's anchor.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from distracting_envs import RegisteredEnv, all_envs
from sb3_core import PAPER_EQUATIONS
from sb3_core.zoo import protocol
from sb3_core.zoo.defaults import with_defaults, without_defaults
from sb3_core.zoo.hyperparams import algorithm_class

HERE = Path(__file__).parent

#: The paper's DCS observation pipeline: render 320x240, resize to 100x100 (the algorithm crops 84x84).
DCS_ENV_KWARGS: dict[str, Any] = {"height": 100, "width": 100, "render_height": 240, "render_width": 320}
#: Evaluation on held-out backgrounds (merged over env_kwargs by sb3_core.zoo.train).
DCS_EVAL_ENV_KWARGS: dict[str, Any] = {"split": protocol.EVAL_SPLIT}

#: CoReSAC: its defaults are the CoRe paper's appendix A (hyperparameter and architecture tables, "Model updates")
#: with the losses and update of the authors' code (apple/ml-core, configs/dcs/core.yaml), which produced the paper's
#: numbers (tests/test_sb3_core_algorithm.py pins them; docs/coresac.md tabulates them). A config names the policy
#: and sets what differs from them.
CORESAC_AUTHORS: dict[str, Any] = {"policy": "CnnPolicy"}
#: The paper's literal world-model equations (section 2.2) instead of the authors' code: sb3_core.PAPER_EQUATIONS.
CORESAC_PAPER_EQUATIONS: dict[str, Any] = {**CORESAC_AUTHORS, **PAPER_EQUATIONS}

#: Robosuite: random 128x128 crops of a 144x144 box of the 256x256 frontview frame; two stride-2 convs. (The DCS
#: encoder sees the default random 84x84 crops of the 100x100 frames, and both the default [1024] x 3 heads.)
CORESAC_DOOR_POLICY_KWARGS: dict[str, Any] = {
    "features_extractor_kwargs": {"crop_size": 128, "cnn_strides": [2, 2, 1, 1, 1]},
}
#: CoRe's Robosuite crop box (top, left, height, width) of the upright 256x256 frame (robosuite-door.md, section 3).
DOOR_ENV_KWARGS: dict[str, Any] = {"render_size": 256, "crop_box": [40, 32, 144, 144]}

#: SB3 SAC baseline: SB3's defaults, plus the protocol values CoReSAC uses (buffer, warm-up, 0.5 updates per step).
SAC_BASELINE: dict[str, Any] = {
    "policy": "CnnPolicy",
    # Three stacked frames, as the DCS paper's pixel SAC baselines (Stone et al. 2021) and every feed-forward pixel
    # agent since SAC-AE: one frame shows no velocity. CoReSAC needs none, its RSSM carries the history.
    "frame_stack": 3,
    "buffer_size": 100_000,  # obs and next_obs: 2 x 100K x 100x100x9 uint8 = 18 GB; lower it on a smaller machine
    "learning_starts": 1000,
    "train_freq": 2,  # one update (SB3's gradient_steps 1) every 2 agent steps, CoRe's update ratio
}

#: SAC+RAD (sb3_core.rad_sac.RADSAC), the CoRe paper's SAC+RAD baseline: RADSAC's defaults are RAD's DMC settings
#: (Laskin et al. 2020, the RAD code's scripts/run.sh and train.py defaults) where SB3's SAC can express them: random
#: 84x84 crops per sampled batch of the 100x100 frames (as CoReSAC's), batch 128, lr 1e-3, tau 0.01, one update per
#: agent step, RAD's [1024, 1024] heads (RADSACPolicy's). The config adds three stacked frames (replay: 2 x 100K x
#: 100x100x9 uint8 = 18 GB, as SB3's SAC).
RADSAC_BASELINE: dict[str, Any] = {"policy": "CnnPolicy", "frame_stack": 3}


def group_name(entry: RegisteredEnv) -> str:
    """The group an ID shares its entry with: its DCS task, or the door task with or without proprioception."""
    if entry.family == "dcs":
        return f"{entry.kwargs['domain']}-{entry.kwargs['task']}"
    return "door-pixels" if entry.kwargs["pixels_only"] else "door"


def door_policy(entry: RegisteredEnv) -> str:
    """Door IDs observe a Dict of pixels and proprioception unless ``-pixels``."""
    return "CnnPolicy" if entry.kwargs["pixels_only"] else "MultiInputPolicy"


def schedule(entry: RegisteredEnv, env_steps: int = protocol.PAPER_ENV_STEPS) -> dict[str, Any]:
    """The per-task keys in agent steps: budget, evaluation and checkpoint intervals."""
    return {
        "n_timesteps": protocol.env_steps_to_agent_steps(env_steps, entry.id),
        "eval_freq": protocol.env_steps_to_agent_steps(protocol.EVAL_EVERY_ENV_STEPS, entry.id),
        "save_freq": protocol.env_steps_to_agent_steps(protocol.CHECKPOINT_EVERY_ENV_STEPS, entry.id),
    }


def family_common(entry: RegisteredEnv) -> dict[str, Any]:
    """Keys every ID of a family shares in every config: the observation pipeline and the evaluation split."""
    if entry.family == "dcs":
        return {
            "env_kwargs": dict(DCS_ENV_KWARGS),
            "eval_env_kwargs": dict(DCS_EVAL_ENV_KWARGS),
            "n_eval_episodes": protocol.TRAIN_EVAL_EPISODES,
        }
    # No video split: evaluation episodes draw fresh distractions from the evaluation seed.
    return {"env_kwargs": dict(DOOR_ENV_KWARGS), "n_eval_episodes": protocol.TRAIN_EVAL_EPISODES}


@dataclasses.dataclass(frozen=True)
class ConfigSpec:
    """One packaged YAML file.

    :param name: file stem (``coresac`` -> ``coresac.yml``).
    :param header: the comment at the top of the file.
    :param common: keys of every entry of a family (family -> mapping), before the family's shared keys.
    :param per_group: keys of one group (task), computed from one of its IDs.
    :param algo: the algorithm (``coresac``, ``radsac``, ``sac``) whose constructor defaults the entries leave out.
    :param ids: the IDs that get an entry.
    """

    name: str
    header: str
    common: Callable[[RegisteredEnv], dict[str, Any]]
    per_group: Callable[[RegisteredEnv], dict[str, Any]]
    algo: str
    ids: Callable[[], list[RegisteredEnv]] = all_envs

    def _family(self, entry: RegisteredEnv) -> dict[str, Any]:
        return _merge(self.common(entry), family_common(entry))

    def _meant(self, entry: RegisteredEnv) -> dict[str, Any]:
        return {**self._family(entry), **self.per_group(entry)}

    def hyperparameters(self) -> dict[str, dict[str, Any]]:
        """What every entry means: its keys with the constructor defaults it leaves out filled in."""
        cls = algorithm_class(self.algo)
        return {e.id: with_defaults(self._meant(e), cls) for e in self.ids()}

    def entries(self) -> dict[str, dict[str, Any]]:
        """Every entry, expanded (what ``yaml.safe_load`` of the rendered file gives for each ID): the keys that
        differ from the constructor defaults, ``policy`` and the keys that are no constructor argument."""
        cls = algorithm_class(self.algo)
        return {e.id: without_defaults(self._meant(e), cls) for e in self.ids()}

    def render(self) -> str:
        """The YAML text: header, one anchor per family, one per group, one alias line per ID."""
        cls = algorithm_class(self.algo)
        lines = [self.header.rstrip(), ""]
        done_families: set[str] = set()
        done_groups: set[str] = set()
        for entry in self.ids():
            family_anchor = f"{self.name}-{entry.family}"
            if entry.family not in done_families:
                done_families.add(entry.family)
                lines += _block(f"x-{family_anchor}", family_anchor, without_defaults(self._family(entry), cls))
            group = group_name(entry)
            if group not in done_groups:
                done_groups.add(group)
                # The group's keys as the whole entry keeps them (a key at its default is left out of both).
                kept = without_defaults(self._meant(entry), cls)
                keys = {key: kept[key] for key in self.per_group(entry) if key in kept}
                lines += _block(
                    f"x-{self.name}-{group}",
                    f"{self.name}-{group}",
                    keys,
                    family_anchor,
                    comment=_comment_schedule(entry),
                )
            lines.append(f"{entry.id}: *{self.name}-{group}")
        return "\n".join(lines) + "\n"


def _merge(common: dict[str, Any], family: dict[str, Any]) -> dict[str, Any]:
    """``common`` plus the family keys it does not set (a config may override the family's observation pipeline)."""
    out = dict(common)
    for key, value in family.items():
        out.setdefault(key, value)
    return out


def _block(
    key: str, anchor: str, mapping: dict[str, Any], merge: str | None = None, comment: str | None = None
) -> list[str]:
    lines = ["", f"{key}: &{anchor}"]
    if merge:
        lines.append(f"  <<: *{merge}")
    if comment:
        lines.append(comment)
    for key, value in mapping.items():
        # Top-level keys in block style, nested values in flow style: one line per hyperparameter.
        flow = None if isinstance(value, (dict, list)) else False
        body = yaml.safe_dump({key: value}, sort_keys=False, default_flow_style=flow, width=120)
        lines += ["  " + line for line in body.splitlines()]
    return lines


def _comment_schedule(entry: RegisteredEnv) -> str:
    repeat = protocol.action_repeat(entry.id)
    return f"  # n_timesteps, eval_freq, save_freq: agent steps (what rl_zoo3 counts) = environment steps / {repeat}"


_HEADER = """\
# {title}
# GENERATED by `python -m zoo_configs.generate` from the env registry and the CoRe paper (appendix A): do not edit,
# change the generator (tests/test_zoo_configs.py checks that this file equals its output).
#
# Units: rl_zoo3 and Stable-Baselines3 count AGENT steps (env.step calls). The paper's budget is 500K ENVIRONMENT
# (physics) steps, so n_timesteps = 500000 // action_repeat (cartpole 8, cheetah/ball_in_cup/reacher 4,
# finger/walker 2; the Robosuite door task has no action repeat).
# Keys only sb3_core.zoo.train reads: eval_env_kwargs (merged over env_kwargs for the evaluation env: the DCS
# validation video split), eval_freq, n_eval_episodes, save_freq (defaults of the CLI flags of the same meaning).
# A key at its constructor default is left out (the algorithm's signature; inside policy_kwargs, the policy's and its
# features extractor's): sb3_core.zoo.defaults.with_defaults(entry, algorithm class) fills them in.
# Train: python -m sb3_core.zoo.train --algo {algo} --env {env} --seed 0 -f logs
"""


_EXAMPLE_ID = "DCS/cheetah-run-dynamic-medium-v0"


def _coresac_common(entry: RegisteredEnv) -> dict[str, Any]:
    if entry.family == "dcs":
        return dict(CORESAC_AUTHORS)
    return {**CORESAC_AUTHORS, "policy_kwargs": CORESAC_DOOR_POLICY_KWARGS}


def _coresac_paper_common(entry: RegisteredEnv) -> dict[str, Any]:
    return {**_coresac_common(entry), **PAPER_EQUATIONS}


def _group(entry: RegisteredEnv) -> dict[str, Any]:
    keys = {} if entry.family == "dcs" else {"policy": door_policy(entry)}
    return {**keys, **schedule(entry)}


CORESAC = ConfigSpec(
    name="coresac",
    header=_HEADER.format(
        title="CoReSAC on every registered ID: the paper's protocol and hyperparameters, the authors' update.",
        algo="coresac",
        env=_EXAMPLE_ID,
    ),
    common=_coresac_common,
    per_group=_group,
    algo="coresac",
)

CORESAC_PAPER_SPEC = ConfigSpec(
    name="coresac-paper",
    header=_HEADER.format(
        title="CoReSAC with the paper's literal loss equations (plain KL, no free nats, squared errors); "
        "coresac.yml is the authors' code.",
        algo="coresac -conf coresac-paper",
        env=_EXAMPLE_ID,
    ),
    common=_coresac_paper_common,
    per_group=_group,
    algo="coresac",
)

SAC = ConfigSpec(
    name="sac",
    header=_HEADER.format(
        title="SB3 SAC baseline on every registered ID, same protocol as coresac.yml.", algo="sac", env=_EXAMPLE_ID
    ),
    common=lambda entry: dict(SAC_BASELINE),
    per_group=_group,
    algo="sac",
)

#: Settings of the CPU-sized configuration: each of the six DCS tasks clean and under dynamic-medium distractions.
CPU_SETTINGS = ("clean", "dynamic-medium")
#: IDs of the CPU-sized configuration, in the registry's order (cartpole first: the cheapest task).
CPU_IDS = tuple(
    sorted(
        (
            e.id
            for e in all_envs()
            if e.family == "dcs" and any(e.id.endswith(f"-{setting}-v0") for setting in CPU_SETTINGS)
        ),
        key=lambda env_id: (not env_id.startswith("DCS/cartpole"), env_id),
    )
)
#: Training budget of the CPU configuration, in environment steps (a fifth of the paper's, the field's "100K").
CPU_ENV_STEPS = 100_000

#: CPU-sized CoReSAC: learns cartpole swingup within about an hour on 2 cores. Against the paper: 64x64 renders
#: cropped to 56x56, 16 sequences of 16 steps, half-width RSSM and 256-wide heads, 100K environment steps. The
#: same for every task; only the schedule and the buffer follow the task's action repeat (:func:`_cpu_group`).
CORESAC_CPU: dict[str, Any] = {
    **CORESAC_AUTHORS,
    "env_kwargs": {"height": 64, "width": 64, "render_height": 64, "render_width": 64, "render_quality": "fast"},
    "n_eval_episodes": 5,
    "batch_size": 16,
    "sequence_length": 16,
    "policy_kwargs": {
        "net_arch": [256, 256],
        "decoder_sizes": [128, 128],
        "features_extractor_kwargs": {
            "crop_size": 56,
            "deterministic_dim": 128,
            "stochastic_dim": 32,
            "obs_mlp_sizes": [128, 128],
            "gru_mlp_sizes": [200, 200],
            "prior_sizes": [200, 200],
            "posterior_sizes": [200, 200],
        },
    },
}


def _cpu_group(entry: RegisteredEnv) -> dict[str, Any]:
    return {
        **schedule(entry, CPU_ENV_STEPS),
        # The whole run fits (100K environment steps / the action repeat): nothing is evicted.
        "buffer_size": protocol.env_steps_to_agent_steps(CPU_ENV_STEPS, entry.id),
        "eval_freq": protocol.env_steps_to_agent_steps(protocol.EVAL_EVERY_ENV_STEPS, entry.id),
        "save_freq": protocol.env_steps_to_agent_steps(20_000, entry.id),
    }


#: IDs of the CPU-sized door configuration (coresac-cpu only): every registered door ID.
CPU_DOOR_IDS = tuple(e.id for e in all_envs() if e.family == "robosuite")
#: The door's CPU budget and intervals, in environment steps (= agent steps: no action repeat). 200K is where
#: robosuite's state-SAC benchmark run passes a return of 240 (issue 43); evaluation every 20K on 10 episodes.
CPU_DOOR_ENV_STEPS, CPU_DOOR_EVAL_EVERY, CPU_DOOR_EVAL_EPISODES = 200_000, 20_000, 10

#: CPU-sized CoReSAC on the door, scaled from the paper's door setting (256 px render, 144 px box, 128 px random
#: crops, two stride-2 convs) by one half in each image side, as coresac-cpu scales the DCS one: a 128 px render,
#: the paper's box scaled to 72 px (the handle stays about 9 px wide), 64 px random crops through the same two
#: stride-2 and three stride-1 convs (64 -> 31 -> 15 -> 13 -> 11 -> 9), 2.5x fewer conv FLOPs than coresac-cpu's
#: DCS encoder; the RSSM, heads, batch and sequence length of the DCS CPU config; the proprioception MLP three
#: layers as the authors' [200]x3, at the CPU config's 128 width. MSAA and shadows off (render_quality "fast"):
#: benchmarks/door_throughput.py measures what that saves (half of a step's CPU time) and changes (edge pixels
#: only: the scene casts no shadows). fp32 (``mixed_precision: "no"``): at these small convolutions bf16 saved
#: nothing on an AVX-512-BF16 core (0.78 against 0.73 CPU-s per update, benchmarks/update_throughput.py
#: --config cpu-door), and fp32 is the reference arithmetic.
CORESAC_CPU_DOOR: dict[str, Any] = {
    **CORESAC_CPU,
    "mixed_precision": "no",
    "env_kwargs": {"render_size": 128, "crop_box": [20, 16, 72, 72], "render_quality": "fast"},
    "n_eval_episodes": CPU_DOOR_EVAL_EPISODES,
    "policy_kwargs": {
        **CORESAC_CPU["policy_kwargs"],
        "features_extractor_kwargs": {
            **CORESAC_CPU["policy_kwargs"]["features_extractor_kwargs"],
            "crop_size": 64,
            "cnn_strides": [2, 2, 1, 1, 1],
            "vector_encoder_sizes": [128, 128, 128],
        },
    },
}


def _cpu_door_group(entry: RegisteredEnv) -> dict[str, Any]:
    return {
        "policy": door_policy(entry),
        "n_timesteps": CPU_DOOR_ENV_STEPS,
        "eval_freq": CPU_DOOR_EVAL_EVERY,
        "save_freq": CPU_DOOR_EVAL_EVERY,
        "buffer_size": CPU_DOOR_ENV_STEPS,  # the whole run: 200K x 72x72x3 uint8 = 3.1 GB
    }


def _cpu_spec(
    name: str, title: str, algo: str, keys: dict[str, Any], door_keys: dict[str, Any] | None = None
) -> ConfigSpec:
    """A config of the CPU-sized protocol: the CPU IDs, budget and schedule, with ``keys`` in every DCS entry and,
    where given, ``door_keys`` in the door entries (:data:`CPU_DOOR_IDS`)."""
    header = _HEADER.format(title=title, algo=f"{algo} -conf {name}", env=CPU_IDS[1]).replace(
        "so n_timesteps = 500000 // action_repeat", "here n_timesteps = 100000 // action_repeat (paper: 500000)"
    )
    ids = CPU_IDS + (CPU_DOOR_IDS if door_keys is not None else ())

    def common(entry: RegisteredEnv) -> dict[str, Any]:
        # The buffer is per task (the group): the paper configs' one-size value would only be overridden.
        chosen = keys if entry.family == "dcs" else door_keys
        return {key: value for key, value in (chosen or {}).items() if key != "buffer_size"}

    return ConfigSpec(
        name=name,
        header=header,
        common=common,
        per_group=lambda entry: _cpu_group(entry) if entry.family == "dcs" else _cpu_door_group(entry),
        algo=algo,
        ids=lambda: [e for e in all_envs() if e.id in ids],
    )


CORESAC_CPU_SPEC = _cpu_spec(
    "coresac-cpu",
    "CoReSAC sized for a 2-core CPU: the six DCS tasks, clean and dynamic-medium, 100K environment steps; "
    "the door, 200K.",
    "coresac",
    CORESAC_CPU,
    CORESAC_CPU_DOOR,
)

#: Pixel SAC on the CPU-sized protocol: the same 64x64 frames, budget, buffer, warm-up and evaluation as
#: coresac-cpu.yml (no crop: SB3's NatureCNN sees the whole frame), SB3's SAC with CoRe's 0.5 updates per step and
#: three stacked frames (replay: 2 x 12.5K x 64x64x9 uint8 = 0.9 GB on cartpole, 3.7 GB at action repeat 2).
SAC_CPU: dict[str, Any] = {
    **SAC_BASELINE,
    "env_kwargs": dict(CORESAC_CPU["env_kwargs"]),
    "n_eval_episodes": CORESAC_CPU["n_eval_episodes"],
}

SAC_CPU_SPEC = _cpu_spec(
    "sac-cpu",
    "Pixel SAC baseline on the CPU-sized protocol of coresac-cpu.yml (same frames, budget, evaluation).",
    "sac",
    SAC_CPU,
)

RADSAC = ConfigSpec(
    name="radsac",
    header=_HEADER.format(
        title="SAC+RAD baseline on every DCS ID (RAD's DMC settings), same protocol as coresac.yml.",
        algo="radsac",
        env=_EXAMPLE_ID,
    ),
    common=lambda entry: dict(RADSAC_BASELINE),
    per_group=_group,
    algo="radsac",
    ids=lambda: [e for e in all_envs() if e.family == "dcs"],
)

#: SAC+RAD on the CPU-sized protocol, scaled as coresac-cpu.yml scales CoReSAC: the same 64x64 frames cropped to
#: 56x56 (RAD: 84 of 100), half RAD's batch (64 of 128, as coresac-cpu halves the sequences), 256-wide heads (RAD
#: 1024, coresac-cpu 256), the same budget, buffer, warm-up and evaluation (replay: 2 x 12.5K x 64x64x9 uint8 =
#: 0.9 GB on cartpole, 3.7 GB at action repeat 2).
RADSAC_CPU: dict[str, Any] = {
    **RADSAC_BASELINE,
    "policy_kwargs": {"net_arch": [256, 256]},
    "crop_size": CORESAC_CPU["policy_kwargs"]["features_extractor_kwargs"]["crop_size"],
    "batch_size": 64,
    "env_kwargs": dict(CORESAC_CPU["env_kwargs"]),
    "n_eval_episodes": CORESAC_CPU["n_eval_episodes"],
}

RADSAC_CPU_SPEC = _cpu_spec(
    "radsac-cpu",
    "SAC+RAD baseline on the CPU-sized protocol of coresac-cpu.yml (same frames, crop, budget, evaluation).",
    "radsac",
    RADSAC_CPU,
)

#: Every generated file.
SPECS: dict[str, ConfigSpec] = {
    spec.name: spec
    for spec in (CORESAC, CORESAC_PAPER_SPEC, CORESAC_CPU_SPEC, SAC, SAC_CPU_SPEC, RADSAC, RADSAC_CPU_SPEC)
}


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) every generated file; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a shipped file differs from the generator")
    parser.add_argument("--out", type=Path, default=HERE, help="folder to write to (default: the package folder)")
    args = parser.parse_args(argv)
    stale = []
    for spec in SPECS.values():
        path = args.out / f"{spec.name}.yml"
        text = spec.render()
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
        else:
            path.write_text(text)
            print(f"wrote {path} ({len(spec.entries())} entries)")
    if stale:
        print(f"out of date (run python -m zoo_configs.generate): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
