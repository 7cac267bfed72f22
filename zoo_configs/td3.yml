# TD3 + hindsight relabelling on pixels, cpu scale: the paper's algorithm (RIG / Skew-Fit / DRAG,
# Castanet et al. 2025) with a smaller VAE and agent so that the default run,
#   python train.py --algo td3 --method drag
# trains in ~15 min on 2 CPU cores with bfloat16 (AMX), ~1 h without (sizing: docs/command-line.md, "Scales").
# The paper scale (82 px, paper VAE, TQC batch 2000, 3x512) is zoo_configs/tqc.yml.
#
# Lookup as in rl-zoo: the section of the exact env id, else `default`. Keys that are not
# sb3_drag settings (learning_rate, batch_size, ...) go to stable_baselines3.TD3.
# `methods:` holds per-method overrides, merged key by key over the section for --method.

default: &default
  n_timesteps: 100000
  # TD3's MultiInputPolicy with the HER reference's exploration (Andrychowicz et al. 2017): a plain
  # TD3 actor saturates after learning_starts and pins the point to a wall (docs/agent-learning.md)
  policy: sb3_drag.policies.ExplorationPolicy
  n_envs: 1
  # --- TD3 (SB3 defaults unless noted; calibration.md: train_freq 4 / gradient_steps 2 is 2.2x faster than 1/1)
  learning_rate: 1.0e-3
  buffer_size: 100000          # >= n_timesteps; a checkpoint stores the whole buffer (48x48x3 uint8 per step)
  learning_starts: 2500        # paper Table 2: warm-up steps
  batch_size: 256
  tau: 0.005
  gamma: 0.98                  # paper Table 2
  train_freq: 4
  gradient_steps: 2
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal           # paper Table 2: Gaussian action noise, std 0.1 (in [-1, 1]-scaled actions)
  noise_std: 0.1
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: torch.nn.ReLU
    action_l2: 1.0             # HER: actor loss + 1.0 * mean(a^2)
    random_action_prob: 0.3    # HER's random_eps: 30 % uniform actions while training
  # --- replay buffer: one frame per transition, HER "future" with 4 relabelled goals (= 0.8)
  replay_buffer_class: sb3_drag.DRAGBuffer
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
    prior_goal_fraction: 0.0
  # --- env: the frames must have the representation's image size
  env_kwargs:
    image_size: 48
  # --- representation (sb3_drag.RepresentationConfig; paper values in docs/command-line.md)
  representation: &representation
    image_size: 48
    latent_dim: 2                # paper Table 1: 2 for the mazes
    channels: [32, 64, 128]      # paper: [32, 64, 128, 256] at 82 px; 16-32-64 collapses to the prior at 48 px
    dense: [256]                 # paper: [512, 128]
    weighter_channels: [16, 32, 64]  # DRAG's weighter; paper: as the encoder (null = the encoder's)
    weighter_dense: [128]
    beta: 0.7                    # paper: 2 at 82 px; 2*(48/82)^2 keeps its KL/likelihood balance (2 can collapse online)
    likelihood: bernoulli
    n_importance_samples: 1      # M
    vae_lr: 1.0e-3
    tau: 0.05                    # EMA of the delayed encoder, Eq. (6)
    ema_per_step: true           # Alg. 1 l. 16; per phase (paper scale) lags ~20 phases, more than a cpu run has
    train_size: 1000             # N frames per epoch
    batch_size: 100              # n
    n_epochs: 10                 # paper: 50
    training_precision: auto     # bfloat16 phases where the CPU/GPU has it natively, else float32
  representation_schedule:       # paper App. A.2.1: every 5k steps up to 300k, then every 10k
    every: 5000
    until: 300000
    every_after: 10000
  # --- training goals: z_g ~ N(0, I) (paper §4.1); mega, lge, goid, svgg in §4.2
  goal_strategy: prior
  goal_strategy_kwargs: {}
  latent_reward:
    distance_threshold: 0.15     # latent δ of the paper's code
    reward_type: sparse
    terminate_on_success: false
  evaluation:                    # success coverage on a fixed set of valid goal states (paper §4)
    n_goals: 1000
    eval_freq: 10000
    goal_seed: 0
    n_eval_envs: 50
    first_eval: 5000             # one early number (~3 min); then rl-zoo's grid 10k, 20k, ...
  methods:
    rig: {}
    skewfit:
      representation:
        alpha: -0.01             # = -1/λ; paper: -1, which collapses the VAE here (docs/imagination.md)
    drag:
      representation:
        lam: 100.0               # paper App. D.3.1 (λ for log-likelihoods summed over pixels)
        weighter_lr: 1.0e-4      # paper 2e-6 over ~200x more weighter steps (4M steps, 50 epochs); see docs

sb3_drag/PixelReachHardWalls-v0:
  <<: *default
  representation:
    <<: *representation
    latent_dim: 3                # paper Table 1: 3 for the arm
