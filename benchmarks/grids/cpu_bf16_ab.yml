# bf16 against fp32 (issue 41): CoReSAC on cartpole swingup dynamic-medium, 100K environment steps, 3 seeds, the
# CPU-sized config with the encoder in bf16 (mixed_precision: bf16, run on a CPU with native bf16: AVX-512-BF16 or
# AMX). The fp32 side is the second CPU table's `coresac` cells (benchmarks/results/cpu_table2/, same config, seeds
# and evaluation protocol, fp32 on AVX2 and AVX-512-BF16 VMs).
# Run it (finished cells are skipped, interrupted ones resume):
#   mkdir -p benchmarks/results/cpu_bf16_ab_runs
#   python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_bf16_ab_runs --grid benchmarks/grids/cpu_bf16_ab.yml \
#       --cpus-per-run 1
#   python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_bf16_ab_runs --summary-steps 20000 50000 100000
# then copy results.csv, cells.csv, summary.* into benchmarks/results/cpu_bf16_ab/ and commit them after every
# finished cell.
envs: [DCS/cartpole-swingup-dynamic-medium-v0]
seeds: [0, 1, 2]
variants:
  coresac-bf16: {algo: coresac, conf: coresac-cpu, params: {mixed_precision: bf16}}
