# λ sensitivity of DRAG (paper App. D.3.1, Fig. 12; goals from the prior): λ ∈ {1, 10, 30, 100, 300, ∞}.
# λ = ∞ makes DRAG's weights uniform, which is RIG (the config rejects lam: .inf with drag), so the
# last variant is method rig. The paper finds the best coverage for λ in [10, 100], slightly best at 100.
# The text does not say which envs the figure used: the four mazes here (edit `envs` to cut the cost).
# 4 envs x 6 variants x 6 seeds = 144 trials, paper scale (TQC, 82 px); for a GPU cluster:
#   python -m sb3_drag.sweep sweeps/lambda.yml --address auto --resources-per-trial cpu=4,gpu=0.25
name: lambda
algos: tqc
conf_file: zoo_configs/tqc.yml
envs:
  - sb3_drag/PixelMaze1-v0
  - sb3_drag/PixelMaze2-v0
  - sb3_drag/PixelMaze3-v0
  - sb3_drag/PixelMaze4-v0
methods: [drag]
grid:
  representation.lam: [1, 10, 30, 100, 300]
variants:
  - {name: rig_laminf, method: rig}   # λ = ∞
seeds: 6
n_timesteps: 4000000
eval_freq: 100000
eval_episodes: 1000
save_freq: 200000
max_failures: 3
keep_checkpoints: false
