# The main comparison at the cpu scale (zoo_configs/td3.yml: 48 px, small VAE, TD3), sized for a
# 2-core machine like benchmarks/compare.py's default preset: PixelMaze1, 3 methods x 2 seeds,
# 60k env steps, one trial per core (about 90 minutes on 2 cores):
#   python -m sb3_drag.sweep sweeps/cpu.yml
name: cpu
algos: td3
envs: [sb3_drag/PixelMaze1-v0]
methods: [rig, skewfit, drag]
seeds: 2
n_timesteps: 60000
eval_freq: 5000
eval_episodes: 1000
save_freq: 10000
max_failures: 2
