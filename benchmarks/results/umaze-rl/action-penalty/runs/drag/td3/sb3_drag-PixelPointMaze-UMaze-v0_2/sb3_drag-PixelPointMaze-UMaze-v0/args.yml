algo: td3
conf_file: /work/wt-ap/zoo_configs/td3.yml
device: auto
env: sb3_drag/PixelPointMaze-UMaze-v0
env_kwargs:
  ball_rgba:
  - 1.0
  - 1.0
  - 1.0
  - 1.0
  ball_scale: 2.0
  image_size: 48
eval_episodes: 48
eval_freq: 50000
gym_packages: []
hyperparams:
  latent_reward.distance_threshold: 0.65
  policy_kwargs.action_l2: 0.0
log_folder: benchmarks/results/umaze-rl/action-penalty/runs/drag
log_interval: -1
method: drag
n_envs: 1
n_eval_envs: 8
n_timesteps: 100000
num_threads: 1
phase_threads: -1
progress: false
resume: null
save_freq: -1
save_replay_buffer: false
seed: 1
tensorboard_log: ''
trained_agent: null
verbose: 1
