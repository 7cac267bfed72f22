# The paper's main comparison (Castanet et al. 2025, Fig. 3 and Table 5): RIG vs Skew-Fit vs DRAG,
# TQC at the paper scale (82 px, zoo_configs/tqc.yml), 6 seeds, 4M env steps, on the four pixel
# mazes and Pixel Reach-Hard-Walls: 5 envs x 3 methods x 6 seeds = 90 trials. Meant for a GPU cluster:
#   python -m sb3_drag.sweep sweeps/main.yml --address auto --resources-per-trial cpu=4,gpu=0.25
# then `python -m sb3_drag.sweep report sweep_results/main` (also run at the end of the sweep).
# On a laptop, sweeps/cpu.yml is the same comparison at the cpu scale.
name: main
algos: tqc
conf_file: zoo_configs/tqc.yml
envs:
  - sb3_drag/PixelMaze1-v0
  - sb3_drag/PixelMaze2-v0
  - sb3_drag/PixelMaze3-v0
  - sb3_drag/PixelMaze4-v0
  - sb3_drag/PixelReachHardWalls-v0
methods: [rig, skewfit, drag]
seeds: 6
n_timesteps: 4000000
eval_freq: 100000                # coverage curves every 100k steps (the yml evaluates every 5k)
eval_episodes: 1000              # |G| = 1000 fixed valid goal states (paper D.2)
save_freq: 200000                # a checkpoint holds the whole replay buffer (~20 GB when full)
max_failures: 3
keep_checkpoints: false          # drop a finished run's checkpoint (its buffer); models and logs stay
