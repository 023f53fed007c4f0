# The second CPU learning table (issue 18): CoReSAC on the corrected default (Theta's critic step at the model lr,
# as the authors' code), SAC+RAD (the paper's baseline) and pixel SAC on three frames, cartpole swingup clean and
# dynamic-medium, 100K environment steps, 3 seeds, the CPU-sized configs (evaluated every 10K environment steps on
# the validation videos). The first table's cells stay in it, carried over by sb3_core.zoo.carry_cells into
# benchmarks/results/cpu_table2/ (the command is in that script):
#   coresac-theta-1e-3  the first table's CoReSAC, whose critic step moved Theta at 1e-3 (the A/B of the change)
#   coresac-joint       the joint update, whose Theta step was at the model lr already (unchanged by the fix)
#   sac                 pixel SAC seeds 0 and 1; seed 2 is new
# Run it (finished cells are skipped, interrupted ones resume):
#   mkdir -p benchmarks/results/cpu_table2_runs
#   cp -r benchmarks/results/cpu_table2 benchmarks/results/cpu_table2_runs/recorded
#   python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_table2_runs --grid benchmarks/grids/cpu_table2.yml \
#       --cpus-per-run 1
#   python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_table2_runs --summary-steps 20000 50000 100000
# then copy results.csv, cells.csv, summary.* (small files only, no run folders) into benchmarks/results/cpu_table2/
# and commit them after every finished cell.
envs: [DCS/cartpole-swingup-clean-v0, DCS/cartpole-swingup-dynamic-medium-v0]
seeds: [0, 1, 2]
variants:
  coresac: {algo: coresac, conf: coresac-cpu}
  radsac: {algo: radsac, conf: radsac-cpu}
  sac: {algo: sac, conf: sac-cpu}
  coresac-theta-1e-3:
    algo: coresac
    conf: coresac-cpu
    params: {critic_model_learning_rate: 0.001}
  coresac-joint:
    algo: coresac
    conf: coresac-cpu
    params: {critic_model_update: joint}
    envs: [DCS/cartpole-swingup-dynamic-medium-v0]
