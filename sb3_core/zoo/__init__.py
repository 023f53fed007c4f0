"""The training tools on top of rl_zoo3: ``python -m sb3_core.zoo.train`` (and ``enjoy``, ``evaluate``, ``plot``,
``video``, ``sweep``, ``sweep_results``, ``carry_cells``), and the checks of trained models and finished grids in
:mod:`sb3_core.zoo.checks`. They import the algorithm (:mod:`sb3_core`) and the environments
(:mod:`distracting_envs`); neither imports them."""
