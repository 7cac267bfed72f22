# TD3 + hindsight relabelling on pixels, cpu scale: the paper's algorithm (RIG / Skew-Fit / DRAG,
# Castanet et al. 2025) with a smaller VAE and agent so that the default run,
#   python train.py --algo td3 --method drag
# trains 100k steps in about 1 h on a plain 2-core CPU (sizing: docs/command-line.md, "Scales").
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
  # --- TD3 (SB3 defaults unless noted; the project's state-oracle calibration: train_freq 4 / gradient_steps 2 is 2.2x faster than 1/1)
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
  noise_type: normal           # paper Table 2: Gaussian action noise, std noise_std = 0.1 (in [-1, 1]-scaled actions)
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: torch.nn.ReLU
    action_l2: 1.0             # HER: actor loss + 1.0 * mean(a^2)
    random_action_prob: 0.3    # HER's random_eps: 30 % uniform actions while training
  # --- sb3_drag settings: only what differs from the defaults of the classes they configure
  # (DRAGBuffer: HER "future" with 4 relabelled goals; RepresentationConfig: the cpu-scale beta-VAE
  # and DRAG/Skew-Fit settings, docs/command-line.md; RepresentationSchedule: the paper's; the latent
  # reward: LatentGoalWrapper's; evaluation: CoverageEvalCallback's). The frames' size is representation.image_size.
  latent_reward:
    new_goal_on_success: true    # a new prior goal at each latent success; it lifted RIG as much as DRAG, on the seeds it was chosen on (docs/agent-learning.md)
  evaluation:                    # success coverage on a fixed set of valid goal states (paper §4)
    n_eval_envs: 50
    first_eval: 5000             # one early number (~3 min); then rl-zoo's grid 10k, 20k, ...

sb3_drag/PixelReachHardWalls-v0:
  <<: *default
  # at 48 px with the Bernoulli likelihood the VAE collapsed to its prior on these frames (benchmarks/results/arm-pixels);
  # with a learned-σ Gaussian at 64 px the check sees the hand: held-out R² 0.73 / 0.92 (benchmarks/results/representation-screen)
  # At this likelihood lam and alpha in nats made DRAG's and Skew-Fit's weights nearly one-hot (ESS 13 and 6 of 100):
  # in units of the per-sample spread they stay in the mazes' range (representation-screen/spread-units)
  n_timesteps: 100000          # the state oracle plateaus by 50k; DRAG from pixels still rises from 50k to 100k (benchmarks/results/arm-rl)
  env_kwargs:
    fast_rendering: true       # no shadows, reflection or anti-aliasing: ~58 instead of ~8 frames/s at 48 px (tqc.yml keeps them)
  latent_reward:
    new_goal_on_success: true
    # the env's δ = 0.1 m in the check's latent units (4.47 per m); 0.15 (0.03 m) halved the state oracle (arm-rl/oracle-variants).
    # DRAG from pixels: 20.3 % of 48 goals, 0.51x the oracle. The runs' own latent scale was 14-19, and a radius of 1.6
    # gave 27.1 % (0.68x), +6.8 points: short of the pre-registered +7, so not adopted (benchmarks/results/arm-rl)
    distance_threshold: 0.45
  representation:
    latent_dim: 3                # paper Table 1: 3 for the arm
    likelihood: gaussian_learned # one pixel σ learned with the VAE (the σ-VAE): R² 0.80 against 0.65 with the Bernoulli
    image_size: 64               # 64 px alone: R² 0.83; with the learned σ (the screen's combination) 0.83 too
    weight_scale: spread         # lam and alpha in units of the minibatch's spread of log p(x) (RepresentationConfig)
    lam: 2.5                     # ESS/n = exp(-1/lam^2) = 0.85 for Gaussian losses: the mazes' RL range, ESS 70-93
    alpha: -0.5                  # exp(-alpha^2) = 0.78: Skew-Fit's RL range on the mazes, ESS 59-88
  evaluation:                    # sized to software rendering: 48 goals spread over the reachable space (issue 45)
    n_goals: 48                  # an evaluation 82-91 s, 6-8 % of a 100k run for two (benchmarks/results/arm-rl); no first_eval:
                                 # this section replaces the default's whole
    eval_freq: 50000
    n_eval_envs: 1               # each goal's episode ends at its first success; one env builds in ~5 s

# Gymnasium-Robotics PointMazes from pixels: the evaluation sized to MuJoCo software rendering
# (~250 frames/s at 48 px on one core, `python benchmarks/env_speed.py --envs PointMaze --clock cpu`):
# an evaluation is <= ~9,600 env steps (goals x horizon): 13 % of a 50k TD3 run on the UMaze. The VAE did not
# see the 8-pixel green ball (benchmarks/results/pointmaze-check); drawn larger and white, with a learned-σ Gaussian
# and 2 latent dimensions, the check sees it: held-out R² 0.99 / 0.99 on the UMaze (benchmarks/results/representation-screen).
# On the Medium and Large maps the same settings reach only 0.58 and 0.24 (the ball stays a few pixels wide): not adopted.
sb3_drag/PixelPointMaze-UMaze-v0:
  <<: *default
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: torch.nn.ReLU
    # no actor penalty: the PointMaze's actions are forces, and HER's action_l2 = 1.0 held the actor's actions at 1-3 % of
    # the bound (the state oracle with it: 26.7 % against 53.8 %); without it DRAG covers 58.3 / 63.5 % of the 48 goals
    # (50k/100k), against 17.7 / 18.8 % (benchmarks/results/umaze-rl/action-penalty)
    action_l2: 0.0
    random_action_prob: 0.3
  latent_reward:
    new_goal_on_success: true
    distance_threshold: 0.65     # the env's δ = 0.45 in latent units (python -m sb3_drag.check: 1.43 latent units per state unit)
  env_kwargs:                    # rendering options only: the physics is Gymnasium-Robotics' as it is
    ball_scale: 2.0              # the ball drawn at twice its radius
    ball_rgba: [1.0, 1.0, 1.0, 1.0]  # and white on the dark floor (drawn 2x: R² 0.93 white, 0.42 green)
  representation:
    likelihood: gaussian_learned
    # latent_dim 2 (the default, the state's dimension): at 4 the check read R² 1.00, but the valid states' encodings
    # are a 2-D sheet in the 4-D latent and only 0.4 % of the prior goals lie within the success radius of any of them
    # (benchmarks/results/umaze-rl); at 2 the check reads 0.99 / 0.99 (representation-screen/umaze-latent-dim-2)
    weight_scale: spread         # as the arm's: lam and alpha in units of the per-sample spread
    lam: 2.5
    alpha: -0.5
  evaluation:
    n_goals: 48                  # x T = 300; three evaluations, ~10 % of a 100k run (benchmarks/results/umaze-rl)
    eval_freq: 50000
    first_eval: 5000             # the untrained agent's number
    n_eval_envs: 8
sb3_drag/PixelPointMaze-Medium-v0:
  <<: *default
  evaluation: {n_goals: 16, eval_freq: 25000, first_eval: 5000, n_eval_envs: 8}  # T = 600
sb3_drag/PixelPointMaze-Large-v0:
  <<: *default
  evaluation: {n_goals: 12, eval_freq: 25000, first_eval: 5000, n_eval_envs: 6}  # T = 800
