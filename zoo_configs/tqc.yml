# TQC + hindsight relabelling on pixels at the PAPER scale (Castanet et al. 2025, Tables 1-2,
# App. A.2): 82 px frames, the paper's VAE (channels 32-64-128-256, dense 512-128, 50 epochs per
# phase), TQC with batch 2000 and 3x512 layers. Meant for a GPU:
#   python train.py --algo tqc --method drag --device cuda
# On 2 CPU cores one env step costs ~0.3 s (the project's calibration runs): 4M steps would take weeks.
#
# Lookup as in rl-zoo: the section of the exact env id, else `default`. Keys that are not
# sb3_drag settings go to sb3_contrib.TQC. `methods:` holds per-method overrides.
#
# Not mapped (no SB3 TQC equivalent): Table 2's "action L2 regularization 0.1" and "Gaussian
# action noise 0.1" (TQC explores through its entropy-regularised stochastic policy).

default: &default
  n_timesteps: 4000000           # the paper's figures run to 4M steps
  # --- TQC (paper Table 2)
  learning_rate: 1.0e-3          # actor and critic
  buffer_size: 1000000           # |B|; a checkpoint stores it whole (82x82x3 uint8 per step: ~20 GB when full)
  learning_starts: 2500          # warm-up steps
  batch_size: 2000
  tau: 0.05                      # target soft update rate
  gamma: 0.98
  train_freq: 1                  # one gradient step per env step (the paper's XPAG loop)
  gradient_steps: 1
  ent_coef: auto                 # XPAG: automatic entropy tuning from 1.0
  target_entropy: auto
  top_quantiles_to_drop_per_net: 2
  policy_kwargs:
    net_arch: [512, 512, 512]
    activation_fn: torch.nn.ReLU
    n_critics: 5                 # XPAG TQC default (the paper's code)
    n_quantiles: 25
  # --- sb3_drag settings: only what differs from the defaults of the classes they configure (the
  # cpu scale, docs/command-line.md). The frames' size is representation.image_size.
  # --- representation (paper Table 1, App. A.2)
  representation: &representation
    image_size: 82
    channels: [32, 64, 128, 256]
    dense: [512, 128]
    weighter_channels: null      # DRAG's weighter: the encoder's architecture (Table 1)
    weighter_dense: null
    beta: 2.0
    ema_per_step: false          # Eq. (6); App. A.2.2: once per phase
    align_latents: false         # cpu-scale fixes (docs/agent-learning.md), not in the paper
    standardize_latents: false
    n_epochs: 50
  representation_schedule:       # every 5k agent steps up to 300k, then every 10k
    first: 5000                  # the paper's first phase (the cpu scale starts at learning_starts)
  evaluation:
    eval_freq: 5000              # the paper's code evaluates every 5k steps
    n_eval_envs: 100
  methods:
    skewfit:
      representation:
        alpha: -1.0
    drag:
      representation:
        weighter_lr: 2.0e-6      # lam: 100, App. D.3.1; Table 1 prints 0.01 = 1/λ (paper-notes §3.3)

sb3_drag/PixelReachHardWalls-v0:
  <<: *default
  representation:
    <<: *representation
    latent_dim: 3
