"""Generate the packaged rl_zoo3 configs from the env registry and the CoRe paper's tables.

    python -m zoo_configs.generate           # rewrite coresac.yml, coresac-cpu.yml and sac.yml next to this file
    python -m zoo_configs.generate --check   # exit 1 if a shipped file differs from the generated text

Every entry comes from ``distracting_envs.registry.all_envs()`` (the IDs), ``distracting_envs.dcs.tasks.TASKS``
(action repeats), ``distracting_envs.robosuite.settings.DOOR_HORIZON`` and ``sb3_core.zoo_protocol`` (budgets,
evaluation), so the configs cannot drift from the registry. The YAML uses one anchor per algorithm and family and one
per task; each env ID is an alias of its task's anchor.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from distracting_envs.dcs.tasks import EPISODE_PHYSICS_STEPS, TASKS
from distracting_envs.registry import RegisteredEnv, all_envs
from distracting_envs.robosuite.settings import DOOR_HORIZON
from sb3_core import zoo_protocol as protocol

HERE = Path(__file__).parent

#: The paper's DCS observation pipeline: render 320x240, resize to 100x100 (the algorithm crops 84x84).
DCS_ENV_KWARGS: dict[str, Any] = {"height": 100, "width": 100, "render_height": 240, "render_width": 320}
#: Evaluation on held-out backgrounds (merged over env_kwargs by sb3_core.train).
DCS_EVAL_ENV_KWARGS: dict[str, Any] = {"split": protocol.EVAL_SPLIT}

#: CoReSAC, CoRe paper appendix A (table of hyperparameters, architecture table, "Model updates").
CORESAC_PAPER: dict[str, Any] = {
    "policy": "CnnPolicy",
    "buffer_size": 100_000,
    "learning_starts": 1000,  # "initial steps": uniform random actions, counted in agent steps as the reference does
    "batch_size": 32,  # sequences per mini-batch (N = 32)
    "sequence_length": 32,  # T = 32
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": [1, "episode"],  # collect one whole episode per iteration, then update
    "ent_coef": "auto",
    "target_entropy": "auto",  # -a_dims
    "learning_rate": 1.0e-3,  # actor and critic
    "model_learning_rate": 3.0e-4,
    "kl_weight": 0.01,
    "reward_weight": 1.0,
    "inverse_dynamics_weight": 1.0,
    "critic_max_grad_norm": 100.0,
    "actor_max_grad_norm": 10.0,
    "model_max_grad_norm": 10.0,
    "policy_kwargs": {"features_extractor_kwargs": {"crop_size": 84}},
}

#: SB3 SAC baseline: SB3 defaults, plus the protocol values CoReSAC uses (buffer, warm-up, 0.5 updates per step).
SAC_BASELINE: dict[str, Any] = {
    "policy": "CnnPolicy",
    "buffer_size": 100_000,  # obs and next_obs: 2 x 100K x 100x100x3 uint8 = 6 GB
    "learning_starts": 1000,
    "batch_size": 256,
    "learning_rate": 3.0e-4,
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": 2,  # one update every 2 agent steps, CoRe's update ratio
    "gradient_steps": 1,
    "ent_coef": "auto",
}


def episode_agent_steps(entry: RegisteredEnv) -> int:
    """Agent steps in one episode of an ID (1000 physics steps / action repeat for DCS, the door horizon otherwise)."""
    if entry.family == "dcs":
        return EPISODE_PHYSICS_STEPS // protocol.action_repeat(entry.id)
    return DOOR_HORIZON


def group_name(entry: RegisteredEnv) -> str:
    """The group an ID shares its entry with: its DCS task, or the Robosuite door task."""
    if entry.family == "dcs":
        return f"{entry.kwargs['domain']}-{entry.kwargs['task']}"
    return "door"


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
    return {"n_eval_episodes": protocol.TRAIN_EVAL_EPISODES}


@dataclasses.dataclass(frozen=True)
class ConfigSpec:
    """One packaged YAML file.

    :param name: file stem (``coresac`` -> ``coresac.yml``).
    :param header: the comment at the top of the file.
    :param common: keys of every entry of a family (family -> mapping), before the family's shared keys.
    :param per_group: keys of one group (task), computed from one of its IDs.
    :param ids: the IDs that get an entry.
    """

    name: str
    header: str
    common: Callable[[RegisteredEnv], dict[str, Any]]
    per_group: Callable[[RegisteredEnv], dict[str, Any]]
    ids: Callable[[], list[RegisteredEnv]] = all_envs

    def entries(self) -> dict[str, dict[str, Any]]:
        """Every entry, expanded (what ``yaml.safe_load`` of the rendered file gives for each ID)."""
        return {e.id: {**self.common(e), **family_common(e), **self.per_group(e)} for e in self.ids()}

    def render(self) -> str:
        """The YAML text: header, one anchor per family, one per group, one alias line per ID."""
        lines = [self.header.rstrip(), ""]
        done_families: set[str] = set()
        done_groups: set[str] = set()
        for entry in self.ids():
            family_anchor = f"{self.name}-{entry.family}"
            if entry.family not in done_families:
                done_families.add(entry.family)
                lines += _block(f"x-{family_anchor}", family_anchor, {**self.common(entry), **family_common(entry)})
            group = group_name(entry)
            if group not in done_groups:
                done_groups.add(group)
                lines += _block(f"x-{self.name}-{group}", f"{self.name}-{group}", self.per_group(entry), family_anchor)
                lines.insert(len(lines) - len(self.per_group(entry)), _comment_schedule(entry))
            lines.append(f"{entry.id}: *{self.name}-{group}")
        return "\n".join(lines) + "\n"


def _block(key: str, anchor: str, mapping: dict[str, Any], merge: str | None = None) -> list[str]:
    lines = ["", f"{key}: &{anchor}"]
    if merge:
        lines.append(f"  <<: *{merge}")
    for key, value in mapping.items():
        # Top-level keys in block style, nested values in flow style: one line per hyperparameter.
        flow = None if isinstance(value, (dict, list)) else False
        body = yaml.safe_dump({key: value}, sort_keys=False, default_flow_style=flow, width=120)
        lines += ["  " + line for line in body.splitlines()]
    return lines


def _comment_schedule(entry: RegisteredEnv) -> str:
    repeat = protocol.action_repeat(entry.id)
    return f"  # agent steps (what rl_zoo3 counts) = 500K / 10K / 50K environment steps / action repeat {repeat}:"


_HEADER = """\
# {title}
# GENERATED by `python -m zoo_configs.generate` from the env registry and the CoRe paper (appendix A): do not edit,
# change the generator (tests/test_zoo_configs.py checks that this file equals its output).
#
# Units: rl_zoo3 and Stable-Baselines3 count AGENT steps (env.step calls). The paper's budget is 500K ENVIRONMENT
# (physics) steps, so n_timesteps = 500000 // action_repeat (cartpole 8, cheetah/ball_in_cup/reacher 4,
# finger/walker 2; the Robosuite door task has no action repeat).
# Keys only sb3_core.train reads: eval_env_kwargs (merged over env_kwargs for the evaluation env: the DCS
# validation video split), eval_freq, n_eval_episodes, save_freq (defaults of the CLI flags of the same meaning).
# Train: python -m sb3_core.train --algo {algo} --env DCS/cheetah-run-dynamic-medium-v0 --seed 0 -f logs
"""


def _coresac_group(entry: RegisteredEnv) -> dict[str, Any]:
    # CoRe: one iteration collects an episode, then takes 0.5 updates per agent step of that episode.
    return {**schedule(entry), "gradient_steps": episode_agent_steps(entry) // 2}


CORESAC = ConfigSpec(
    name="coresac",
    header=_HEADER.format(title="CoReSAC on every registered ID: the paper's protocol and hyperparameters.", algo="coresac"),
    common=lambda entry: dict(CORESAC_PAPER),
    per_group=_coresac_group,
)

SAC = ConfigSpec(
    name="sac",
    header=_HEADER.format(title="SB3 SAC (CnnPolicy) baseline on every registered ID, same protocol as coresac.yml.", algo="sac"),
    common=lambda entry: dict(SAC_BASELINE),
    per_group=schedule,
)

#: Every generated file.
SPECS: dict[str, ConfigSpec] = {spec.name: spec for spec in (CORESAC, SAC)}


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
