"""The Robosuite door-opening task (Panda, Jaco) under static color, lighting and camera distractions.

``import distracting_envs`` registers the ``Robosuite/door-*`` IDs from :mod:`distracting_envs.robosuite.settings`
without importing robosuite; it is imported when an environment is first built, e.g.
``gym.make("Robosuite/door-panda-color-lighting-v0")`` or ``distracting_envs.robosuite.RobosuiteDoorEnv(...)``.
"""

__all__ = ["RobosuiteDoorEnv"]


def __getattr__(name: str):
    # Lazy, so that reading the settings tables (the registry does) does not import robosuite.
    if name == "RobosuiteDoorEnv":
        from distracting_envs.robosuite.door import RobosuiteDoorEnv

        return RobosuiteDoorEnv
    raise AttributeError(f"module 'distracting_envs.robosuite' has no attribute {name!r}")
