# M ablation (paper App. D.3.2, Fig. 13): M ∈ {1, 10} importance samples in the log p(x) estimate
# L̃, for DRAG and Skew-Fit. The paper finds no significant effect ("increasing M even slightly
# decreases success coverage"): DRAG's edge comes from its smooth weights, not from better likelihoods.
# The text does not say which envs the figure used: the four mazes here (edit `envs` to cut the cost).
# 4 envs x 2 methods x 2 M x 6 seeds = 96 trials, paper scale (TQC, 82 px); for a GPU cluster:
#   python -m sb3_drag.sweep sweeps/m_ablation.yml --address auto --resources-per-trial cpu=4,gpu=0.25
name: m_ablation
algos: tqc
conf_file: zoo_configs/tqc.yml
envs:
  - sb3_drag/PixelMaze1-v0
  - sb3_drag/PixelMaze2-v0
  - sb3_drag/PixelMaze3-v0
  - sb3_drag/PixelMaze4-v0
variants:                          # M = representation.n_importance_samples
  - {name: skewfit_M1, method: skewfit, hyperparams: {representation.n_importance_samples: 1}}
  - {name: skewfit_M10, method: skewfit, hyperparams: {representation.n_importance_samples: 10}}
  - {name: drag_M1, method: drag, hyperparams: {representation.n_importance_samples: 1}}
  - {name: drag_M10, method: drag, hyperparams: {representation.n_importance_samples: 10}}
seeds: 6
n_timesteps: 4000000
eval_freq: 100000
eval_episodes: 1000
save_freq: 200000
max_failures: 3
keep_checkpoints: false
