# The door on a CPU (issues 43 and 50), stage 1: CoReSAC with coresac-cpu's door entry (128 px render, 72 px box, 64 px
# random crops, the CPU model sizes; zoo_configs/generate.py says why each) on Panda under color-and-lighting
# distractions, image and proprioception, 200K environment steps (= agent steps: no action repeat), 10 evaluation
# episodes every 20K with return and success rate (evaluations.npz "successes"). One seed; a second if stage 1
# learns (an evaluation with success, or a return above 100 by 200K).
# Run it from a worktree pinned at one commit (finished cells are skipped, interrupted ones resume from their
# newest checkpoint, every 20K steps):
#   git worktree add --detach ../grid_door HEAD && cd ../grid_door
#   mkdir -p benchmarks/results/cpu_door_runs
#   PYTHONPATH=. python -m sb3_core.zoo.sweep -f benchmarks/results/cpu_door_runs --grid benchmarks/grids/cpu_door.yml \
#       --cpus-per-run 1 --num-cpus 1
#   python -m sb3_core.zoo.sweep_results benchmarks/results/cpu_door_runs --summary-steps 100000 200000
# then copy results.csv, cells.csv and summary.* into benchmarks/results/cpu_door/ and commit them after every
# evaluation worth keeping and at every stop.
envs: [Robosuite/door-panda-color-lighting-v0]
seeds: [0]
final_episodes: 20
# The one-pass update (critic_model_update: joint), the six-task table's CoReSAC row (issue 54, benchmarks/grids/
# cpu_six_tasks.yml): docs/training.md, "The door on a CPU", gives its cost against the two-pass update's.
variants:
  coresac-joint: {algo: coresac, conf: coresac-cpu, params: {critic_model_update: joint}}
