"""Packaged rl_zoo3 hyperparameter files: ``coresac.yml``, ``coresac-cpu.yml`` and ``sac.yml``.

They are generated from the environment registry and the paper's tables by ``python -m zoo_configs.generate``;
``tests/test_zoo_configs.py`` fails when a shipped file differs from what the generator writes.
"""
