batch_size: 256
buffer_size: 100000
env_kwargs:
  ball_rgba:
  - 1.0
  - 1.0
  - 1.0
  - 1.0
  ball_scale: 2.0
evaluation:
  deterministic: true
  eval_freq: 50000
  first_eval: 5000
  goal_seed: 0
  n_eval_envs: 8
  n_goals: 48
gamma: 0.98
goal_strategy: prior
goal_strategy_kwargs: {}
gradient_steps: 2
latent_reward:
  distance_threshold: 0.65
  new_goal_on_success: true
  reward_type: sparse
  terminate_on_success: false
learning_rate: 0.001
learning_starts: 2500
n_envs: 1
n_steps: 1
n_timesteps: 100000
noise_std: 0.1
noise_type: normal
optimize_memory_usage: false
policy: sb3_drag.policies.ExplorationPolicy
policy_delay: 2
policy_kwargs:
  action_l2: 0.0
  activation_fn: torch.nn.ReLU
  net_arch:
  - 256
  - 256
  random_action_prob: 0.3
replay_buffer_class: sb3_drag.DRAGBuffer
replay_buffer_kwargs: {}
representation:
  align_latents: true
  alpha: -0.5
  batch_size: 100
  beta: 0.7
  centre_latents: true
  channels:
  - 32
  - 64
  - 128
  dense:
  - 256
  ema_per_step: true
  encode_batch_size: 256
  gaussian_std: 0.1
  image_size: 48
  lam: 2.5
  latent_dim: 2
  likelihood: gaussian_learned
  method: drag
  min_latent_spread: null
  n_epochs: 10
  n_importance_samples: 1
  settings: {}
  standardize_latents: true
  standardize_weighted: false
  tau: 0.05
  train_size: 1000
  training_precision: auto
  vae_lr: 0.001
  weight_scale: spread
  weighter_channels:
  - 16
  - 32
  - 64
  weighter_dense:
  - 128
  weighter_lr: 0.0001
representation_schedule:
  every: 5000
  every_after: 10000
  first: null
  until: 300000
stats_window_size: 100
target_noise_clip: 0.5
target_policy_noise: 0.2
tau: 0.005
train_freq: 4
