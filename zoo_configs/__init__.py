"""Packaged rl_zoo3 hyperparameter files: ``coresac.yml``, ``coresac-paper.yml``, ``coresac-cpu.yml``, ``sac.yml``,
``sac-cpu.yml``, ``radsac.yml`` and ``radsac-cpu.yml``.

They are generated from the environment registry and the paper's tables by ``python -m zoo_configs.generate``, and
hold only what differs from the constructors' defaults (``sb3_core.zoo.defaults.with_defaults`` fills those in);
``tests/test_zoo_configs.py`` fails when a shipped file differs from what the generator writes.
"""
