"""Gymnasium environments for robust control from pixels: the Distracting Control Suite and the Robosuite door task.

Importing this package registers every ``DCS/...`` and ``Robosuite/...`` ID::

    import gymnasium as gym
    import distracting_envs

    env = gym.make("DCS/cheetah-run-dynamic-medium-v0")

It also picks a headless OpenGL backend (``MUJOCO_GL=egl``) unless one is set, before dm_control is imported.
"""

from distracting_envs._headless import set_headless_default

set_headless_default()

from distracting_envs.registry import RegisteredEnv, all_envs, env_info, list_ids, register_all  # noqa: E402

register_all()

__all__ = ["RegisteredEnv", "all_envs", "env_info", "list_ids", "register_all", "make_dcs_env", "make_dm_env"]
__version__ = "0.1.0"


def __getattr__(name: str):
    # Import the dm_control-heavy modules only when asked for, so `import distracting_envs` stays light.
    if name in ("make_dcs_env", "make_dm_env"):
        from distracting_envs.dcs import env as _env

        return getattr(_env, name)
    raise AttributeError(f"module 'distracting_envs' has no attribute {name!r}")
