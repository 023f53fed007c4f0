"""Every DCS ID is registered, follows the grammar, maps to the right kwargs, and makes."""

import re

import gymnasium as gym
import pytest

import distracting_envs
from distracting_envs.dcs.tasks import TASKS
from distracting_envs.registry import dcs_envs, door_envs

DCS_ID = re.compile(
    r"^DCS/(?P<task>[a-z_]+-[a-z]+)-(?:clean|(?P<mode>static|dynamic)-(?:(?P<kind>background|camera|color)-)?"
    r"(?P<difficulty>easy|medium|hard))-v0$"
)


def test_150_dcs_ids_follow_the_grammar():
    ids = [e.id for e in dcs_envs()]
    assert len(ids) == len(set(ids)) == 150
    for env_id in ids:
        match = DCS_ID.match(env_id)
        assert match, env_id
        assert match["task"] in TASKS
    assert "DCS/cheetah-run-dynamic-medium-v0" in ids
    assert "DCS/ball_in_cup-catch-dynamic-background-hard-v0" in ids


def test_ids_are_in_the_gymnasium_registry_with_matching_kwargs():
    for entry in dcs_envs():
        spec = gym.spec(entry.id)
        assert spec.kwargs == entry.kwargs
        match = DCS_ID.match(entry.id)
        kwargs = spec.kwargs
        if match["mode"] is None:
            assert kwargs["distractions"] == ()
        else:
            assert kwargs["dynamic"] == (match["mode"] == "dynamic")
            assert kwargs["difficulty"] == match["difficulty"]
            expected = (match["kind"],) if match["kind"] else ("background", "camera", "color")
            assert kwargs["distractions"] == expected


def test_list_ids_covers_dcs_and_door():
    ids = distracting_envs.list_ids()
    assert len(ids) == 150 + len(door_envs()) == 162
    assert ids[:150] == [e.id for e in dcs_envs()]


def test_every_dcs_id_makes():
    # Construction only (no reset, so no render and no video decode): about 0.05 s per ID.
    for entry in dcs_envs():
        env = gym.make(entry.id, **{"height": 36, "width": 36})
        unwrapped = env.unwrapped
        task = TASKS[f"{unwrapped.domain}-{unwrapped.task_name}"]
        assert unwrapped.action_repeat == task.action_repeat
        assert env.observation_space.shape == (36, 36, 3)
        env.close()


def test_unknown_namespace_id_fails_clearly():
    with pytest.raises(gym.error.Error):
        gym.make("DCS/cheetah-run-dynamic-extreme-v0")


def test_env_info_gives_the_protocol_facts_of_every_id() -> None:
    import distracting_envs
    from distracting_envs.dcs.tasks import TASKS

    for entry in distracting_envs.all_envs():
        info = distracting_envs.env_info(entry.id)
        if entry.family == "dcs":
            task = TASKS[f"{entry.kwargs['domain']}-{entry.kwargs['task']}"]
            assert info.action_repeat == task.action_repeat and info.episode_agent_steps * task.action_repeat == 1000
        else:
            assert (info.action_repeat, info.episode_agent_steps) == (1, 500)
    assert distracting_envs.env_info("DCS/cartpole-swingup-dynamic-medium-v0").action_repeat == 8
    with pytest.raises(KeyError, match="did you mean"):
        distracting_envs.env_info("DCS/cartpole-swingup-clen-v0")
