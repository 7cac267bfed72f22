algo: td3
conf_file: /work/wt-camp/zoo_configs/td3.yml
device: auto
env: sb3_drag/PixelMaze2-v0
env_kwargs:
  image_size: 48
eval_episodes: 1000
eval_freq: 10000
gym_packages: []
hyperparams:
  policy_kwargs.random_action_prob: 0.1
log_folder: /work/main/benchmarks/results/exploration/low/runs/drag
log_interval: -1
method: drag
n_envs: 1
n_eval_envs: 50
n_timesteps: 100000
num_threads: 1
phase_threads: -1
progress: false
resume: null
save_freq: -1
save_replay_buffer: false
seed: 3
tensorboard_log: ''
trained_agent: null
verbose: 1
