# The first learning table (issue 9): CoReSAC against pixel SAC on cartpole swingup, clean and dynamic-medium, with
# the CPU-sized configs (100K environment steps, evaluated every 10K on the validation split), plus CoReSAC's joint
# update on dynamic-medium. Run it (cells already finished are skipped, interrupted ones resume):
#   python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_table_runs --grid benchmarks/grids/cpu_table.yml \
#       --cpus-per-run 1
# then copy results.csv / summary.md (small files only, no run folders) into benchmarks/results/cpu_table/.
# The shipped table has a third seed of the CoReSAC variants: the same command with
#   --variant coresac coresac-joint --seed 2
# On another machine, first `mkdir -p benchmarks/results/cpu_table_runs` and
# `cp -r benchmarks/results/cpu_table benchmarks/results/cpu_table_runs/recorded`: the
# finished cells recorded there are then skipped and kept (docs/sweeps.md, "On another machine").
# Pixel SAC (sac-cpu.yml) sees three stacked frames, as the DCS paper's SAC baselines; sac-1frame is the same SAC on
# one frame (the first two cells were run that way before sac-cpu.yml stacked frames), kept as a measured row.
envs: [DCS/cartpole-swingup-clean-v0, DCS/cartpole-swingup-dynamic-medium-v0]
seeds: [0, 1]
variants:
  coresac: {algo: coresac, conf: coresac-cpu}
  sac: {algo: sac, conf: sac-cpu}
  sac-1frame:
    algo: sac
    conf: sac-cpu
    params: {frame_stack: 1}
    envs: [DCS/cartpole-swingup-dynamic-medium-v0]
  coresac-joint:
    algo: coresac
    conf: coresac-cpu
    params: {critic_model_update: joint}
    envs: [DCS/cartpole-swingup-dynamic-medium-v0]
