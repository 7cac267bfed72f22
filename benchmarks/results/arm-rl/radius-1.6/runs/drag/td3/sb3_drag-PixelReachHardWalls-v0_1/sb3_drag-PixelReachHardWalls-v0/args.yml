algo: td3
conf_file: /work/wt-arm2/zoo_configs/td3.yml
device: auto
env: sb3_drag/PixelReachHardWalls-v0
env_kwargs:
  fast_rendering: true
  image_size: 64
eval_episodes: 48
eval_freq: 50000
gym_packages: []
hyperparams:
  latent_reward.distance_threshold: 1.6
log_folder: benchmarks/results/arm-rl/radius-1.6/runs/drag
log_interval: -1
method: drag
n_envs: 1
n_eval_envs: 1
n_timesteps: 100000
num_threads: 1
phase_threads: -1
progress: false
resume: null
save_freq: -1
save_replay_buffer: false
seed: 0
tensorboard_log: ''
trained_agent: null
verbose: 1
