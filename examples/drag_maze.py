import sb3_drag
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from sb3_drag import (CoverageEvalCallback, DRAGBuffer, LatentGoalWrapper, Representation,
                      RepresentationCallback, RepresentationSchedule)

env_id = "sb3_drag/PixelMaze1-v0"  # 48 px frames, the size Representation() expects
representation = Representation(method="drag", latent_dim=2, lam=100.0, n_epochs=5, seed=0)
env = LatentGoalWrapper(make_vec_env(env_id, n_envs=2, seed=0), representation, seed=0)
model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, buffer_size=10_000, learning_starts=1000,
            train_freq=4, gradient_steps=2, policy_kwargs=dict(net_arch=[256, 256]), seed=0)
callbacks = [
    RepresentationCallback(representation, RepresentationSchedule(every=1000), save_path="logs/example"),
    CoverageEvalCallback(make_vec_env(env_id, n_envs=50, seed=1), representation, n_goals=100,
                         eval_freq=1500, log_path="logs/example"),
]
model.learn(total_timesteps=3000, callback=callbacks)
print("success coverage:", callbacks[1].last_coverage)
