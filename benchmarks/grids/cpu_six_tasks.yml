# The six-task table (issue 42): CoReSAC against SAC+RAD on the paper's six DCS tasks under dynamic-medium
# distractions, 100K environment steps each, 3 seeds, the CPU-sized configs (coresac-cpu, radsac-cpu: each task's
# action repeat, a buffer that holds the whole run, 5 validation episodes every 10K environment steps).
# Cheapest task first (action repeat 8, then 4, then 2), both algorithms of a task before the next (order: envs).
# Run it from a worktree pinned at one commit, two cells at a time (finished cells are skipped, interrupted ones
# resume from their newest checkpoint):
#   git worktree add --detach ../grid HEAD && cd ../grid
#   mkdir -p benchmarks/results/cpu_six_tasks_runs
#   cp -r benchmarks/results/cpu_six_tasks benchmarks/results/cpu_six_tasks_runs/recorded   # cells finished elsewhere
#   PYTHONPATH=. python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_six_tasks_runs \
#       --grid benchmarks/grids/cpu_six_tasks.yml --cpus-per-run 1
#   python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_six_tasks_runs --summary-steps 50000 100000
# then copy results.csv, cells.csv and summary.* into benchmarks/results/cpu_six_tasks/ and commit them after every
# finished cell. cells.csv records each attempt's commit, precision and CPU capability.
# Precision: CoReSAC's "auto" (bf16 where the CPU has it natively, fp32 elsewhere), settled by the bf16 A/B
# (benchmarks/results/cpu_bf16_ab/, docs/results-bf16.md: three bf16 seeds against fp32's at 100K). cells.csv
# records each attempt's precision. The CoReSAC cartpole cells are the A/B's three bf16 cells (same config, seeds,
# evaluation and arithmetic as "auto" on an AVX-512-BF16 machine), their run folders carried in whole (cp -al) so
# that the sweep gives them the 20-episode final evaluation; the SAC+RAD cartpole cells of cpu_table2 are rerun,
# their final models being gone (no 20-episode evaluation possible).
envs:
  - DCS/cartpole-swingup-dynamic-medium-v0
  - DCS/ball_in_cup-catch-dynamic-medium-v0
  - DCS/reacher-easy-dynamic-medium-v0
  - DCS/cheetah-run-dynamic-medium-v0
  - DCS/finger-spin-dynamic-medium-v0
  - DCS/walker-walk-dynamic-medium-v0
seeds: [0, 1, 2]
order: envs
final_episodes: 20  # each finished cell's final model on 20 validation episodes: final.csv, final.md (the table)
# coresac-joint (issue 54): the one-pass update (critic_model_update: joint, one encoder and RSSM pass per update
# instead of two, 1.8x fewer CPU-s per update on AVX2). Its three cartpole cells are the check: unless their 100K
# mean is more than 1.5 s.e. of the difference below the sequential cells' (coresac, kept as a measured row), it is
# the table's CoReSAC row on every task. The package's defaults stay the authors' two-pass update.
variants:
  coresac: {algo: coresac, conf: coresac-cpu, envs: [DCS/cartpole-swingup-dynamic-medium-v0]}
  coresac-joint: {algo: coresac, conf: coresac-cpu, params: {critic_model_update: joint}}
  radsac: {algo: radsac, conf: radsac-cpu}
