# τ ablation (paper Fig. 7, App. A.2.2): EMA rate of the delayed encoder, Eq. (6), τ ∈ {1, 0.05, 0.01}
# (τ = 1: no smoothing). The paper finds 0.05 best for all three methods; 1 less stable; 0.01 too slow.
# The EMA is applied once per VAE phase (representation.ema_per_step: false, paper-notes §2.4).
# The text does not say which envs the figure used: the four mazes here (edit `envs` to cut the cost).
# 4 envs x 3 methods x 3 τ x 6 seeds = 216 trials, paper scale (TQC, 82 px); for a GPU cluster:
#   python -m sb3_drag.sweep sweeps/tau_ablation.yml --address auto --resources-per-trial cpu=4,gpu=0.25
name: tau_ablation
algos: tqc
conf_file: zoo_configs/tqc.yml
envs:
  - sb3_drag/PixelMaze1-v0
  - sb3_drag/PixelMaze2-v0
  - sb3_drag/PixelMaze3-v0
  - sb3_drag/PixelMaze4-v0
methods: [rig, skewfit, drag]
grid:
  representation.tau: [1, 0.05, 0.01]
seeds: 6
n_timesteps: 4000000
eval_freq: 100000
eval_episodes: 1000
save_freq: 200000
max_failures: 3
keep_checkpoints: false
