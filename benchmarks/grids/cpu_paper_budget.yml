# The paper's budget on a CPU (issue 19): cartpole swingup dynamic-medium at 500K environment steps (62,500 agent
# steps at action repeat 8), evaluated every 10K environment steps on the validation videos, CoReSAC on the CPU
# config with the corrected default (3 seeds) against SAC+RAD on its CPU config (3 seeds), and clean CoReSAC as
# the no-distraction reference (2 seeds). The paper's cell (CoRe paper, dynamic-medium table): CoRe 354 ± 26,
# SAC+RAD 192 ± 6; clean CoRe 796 ± 19.
# Run it two cells at a time (finished cells are skipped, interrupted ones resume from their newest checkpoint):
#   python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_paper_budget_runs --grid benchmarks/grids/cpu_paper_budget.yml \
#       --cpus-per-run 1 --num-cpus 2
#   python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_paper_budget_runs --summary-steps 100000 250000 500000 \
#       --window-steps 100000 --compare coresac radsac
# and copy results.csv, cells.csv, summary.*, windows.*, comparison.* and the curves into
# benchmarks/results/cpu_paper_budget/
# after every finished cell. On another machine, first copy that folder in as recorded/ (docs/sweeps.md, "On another
# machine").
envs: [DCS/cartpole-swingup-dynamic-medium-v0]
seeds: [0, 1, 2]
train_args: [-n, "62500", --eval-freq, "1250"]
# buffer_size 62500: the whole run fits, as the paper's 100K-step buffer holds its 62,500 agent steps (CoReSAC
# 0.8 GB of 64x64 frames; SAC+RAD stores obs and next_obs of 3 stacked frames, 4.6 GB).
# mixed_precision 'no': every CoReSAC cell trains in fp32 whichever machine runs it, as the second table's did
# ("auto" would pick bf16 on an AMX or AVX-512-BF16 CPU and fp32 on an AVX2 one, so seeds run on different machines
# would differ in arithmetic). SAC+RAD trains in fp32 everywhere.
variants:
  coresac: {algo: coresac, conf: coresac-cpu, params: {buffer_size: 62500, mixed_precision: "no"}}
  radsac: {algo: radsac, conf: radsac-cpu, params: {buffer_size: 62500}}
  coresac-clean:
    algo: coresac
    conf: coresac-cpu
    params: {buffer_size: 62500, mixed_precision: "no"}
    envs: [DCS/cartpole-swingup-clean-v0]
    seeds: [0, 1]
