"""The representation check: the readout's numbers, the verdict, ``python -m sb3_drag.check`` and the blind warning."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from latent_agent import TINY_YML_REPRESENTATION
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback
from sb3_drag.callbacks import BlindRepresentationWarning, SuccessRadiusWarning
from sb3_drag.zoo.check import main, success_radius_line
from sb3_drag.envs import PixelEnv
from sb3_drag.readout import (
    PhaseReadout,
    blind_phases,
    first_phase_at,
    latent_scale,
    likelihood_gain,
    local_latent_scales,
    reward_agreement,
    state_r2,
    verdict,
)
from sb3_drag.representation.vae import ConvBetaVAE
from sb3_drag.schedule import RepresentationSchedule

CONSTANT_ID, PLAIN_ID = "tests/ConstantFrame-v0", "tests/PlainFrame-v0"


class ConstantFrameEnv(PixelEnv):
    """A point in the unit square whose frame never shows it: blind by construction."""

    success_threshold = 0.1
    horizon = 20
    state_dim = 2

    def __init__(self, image_size: int = 32) -> None:
        self.observation_space = spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._frame = np.random.default_rng(0).integers(0, 256, (image_size, image_size, 3), dtype=np.uint8)
        self._state = np.zeros(2)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._state, self._t = np.full(2, 0.5), 0
        return self._current_frame(), {"state": self._state.copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._state = np.clip(self._state + 0.05 * np.asarray(action), 0.0, 1.0)
        self._t += 1
        return self._current_frame(), 0.0, False, self._t >= self.horizon, {"state": self._state.copy()}

    def sample_valid_states(self, n: int, seed: int | None = None) -> np.ndarray:
        return np.random.default_rng(seed).uniform(0.0, 1.0, (n, 2))

    def render_states(self, states: np.ndarray) -> np.ndarray:
        return np.repeat(self._frame[None], len(states), axis=0)

    def set_state(self, state: np.ndarray) -> np.ndarray:
        self._state = np.asarray(state, dtype=np.float64)
        return self._current_frame()

    def _current_frame(self) -> np.ndarray:
        return self._frame.copy()


class PlainFrameEnv(gym.Env[np.ndarray, np.ndarray]):
    """A plain gymnasium env with frames: no sample_valid_states; ``info["state"]`` unless ``with_state`` is off."""

    def __init__(self, with_state: bool = True) -> None:
        self.inner, self.with_state = ConstantFrameEnv(), with_state
        self.observation_space, self.action_space = self.inner.observation_space, self.inner.action_space

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.inner.reset(seed=seed)
        return obs, info if self.with_state else {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.inner.step(action)
        return obs, reward, terminated, truncated, info if self.with_state else {}


for env_id, entry_point in [(CONSTANT_ID, ConstantFrameEnv), (PLAIN_ID, PlainFrameEnv)]:
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=entry_point, max_episode_steps=ConstantFrameEnv.horizon)

TINY_PARAMS = [f"representation.{k}:{v}".replace(" ", "") for k, v in TINY_YML_REPRESENTATION.items()]


def readouts(r2: list[float], kl: float = 5.0) -> list[PhaseReadout]:
    return [PhaseReadout(i + 1, 100.0, kl, (kl,), r, r, 1.0, 100.0, 1.0) for i, r in enumerate(r2)]


def test_state_r2_is_one_for_a_map_of_the_states_and_at_most_zero_for_noise() -> None:
    rng = np.random.default_rng(0)
    train, test = rng.uniform(-1, 1, (400, 2)), rng.uniform(-1, 1, (200, 2))
    rotation = np.array([[2.0, 1.0], [-1.0, 3.0]])
    linear, knn = state_r2(train @ rotation, train, test @ rotation, test)
    assert linear > 0.999 and knn > 0.95
    linear, knn = state_r2(rng.normal(size=(400, 2)), train, rng.normal(size=(200, 2)), test)
    assert linear < 0.05 and knn < 0.05


def test_likelihood_gain_is_what_a_code_can_gain_over_the_mean_frame() -> None:
    frames = np.zeros((4, 2, 2, 3), np.uint8)
    frames[:2] = 255  # drawn exactly they cost 0; as their grey mean, 12 pixels x ln 2 each
    assert likelihood_gain(frames, "bernoulli", 0.1) == pytest.approx(12 * np.log(2))
    assert likelihood_gain(frames, "gaussian", 0.1) == pytest.approx(12 * 0.25 / (2 * 0.01))
    assert likelihood_gain(np.full((3, 2, 2, 3), 90, np.uint8), "bernoulli", 0.1) == pytest.approx(0.0, abs=1e-9)


def test_latent_scale_is_latent_units_per_state_unit_between_nearby_states() -> None:
    rng = np.random.default_rng(0)
    states = rng.uniform(-1, 1, (500, 2))
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    assert latent_scale(3.0 * states @ rotation + 5.0, states) == pytest.approx(3.0)
    folded = np.abs(states)  # a map that folds the square: nearby states stay nearby, scale 1
    assert latent_scale(folded, states) == pytest.approx(1.0, abs=0.05)
    assert latent_scale(rng.normal(size=(500, 2)), states) > 10  # no map: nearby states land far apart
    stretched = np.where(states[:, :1] > 0, 4.0, 1.0) * states  # the right half stretched 4x
    scales = local_latent_scales(stretched, states)
    assert np.median(scales[states[:, 0] > 0.2]) == pytest.approx(4.0, rel=0.05)
    assert np.median(scales[states[:, 0] < -0.2]) == pytest.approx(1.0, rel=0.05)


def test_reward_agreement_is_the_precision_and_recall_of_the_latent_success() -> None:
    states = np.array([[0.0, 0.0], [0.1, 0.0], [3.0, 0.0], [3.1, 0.0]])
    assert reward_agreement(2 * states, states, radius=0.3, delta=0.15) == (1.0, 1.0)  # a faithful map, radius 2δ
    folded = states.copy()
    folded[2:] -= [2.8, 0.0]  # the far pair put next to the near one, as across a wall: (0.2, 0) and (0.3, 0)
    precision, recall = reward_agreement(folded, states, radius=0.25, delta=0.15)
    # latent pairs within 0.25: (0,1), (0,2), (1,2), (1,3), (2,3) and back: 10; of them within δ in state: (0,1), (2,3)
    assert (precision, recall) == (pytest.approx(4 / 10), 1.0)
    assert reward_agreement(states, states, radius=0.01, delta=0.15)[1] == 0.0  # too small a radius: no success seen


def test_the_success_radius_line_says_when_the_latent_reward_misses_the_envs_delta() -> None:
    scales = np.linspace(0.2, 2.2, 101)  # median 1.2, 10th and 90th percentiles 0.4 and 2.0
    line = success_radius_line(scales, env_delta=0.45, threshold=0.15)  # the UMaze: 0.54 latent units against 0.15
    assert line.startswith("latent scale: 1.20 latent units per state unit (0.40-2.00 over 80 % of the states)")
    assert "0.12 state units" in line and "δ = 0.45 is 0.54 latent units" in line
    assert line.endswith("set -params latent_reward.distance_threshold:0.54")
    assert "set -params" not in success_radius_line(np.full(9, 0.8), env_delta=0.15, threshold=0.15)  # a PixelMaze
    assert "δ" not in success_radius_line(np.full(9, 0.8), env_delta=None, threshold=0.15)
    assert success_radius_line(np.zeros(9), env_delta=0.15, threshold=0.15).endswith("do not move with the state")


def test_verdict_tells_seeing_still_learning_and_blind_apart() -> None:
    sees, line = verdict(readouts([0.1, 0.5, 0.92, 0.95]), gain=300.0)
    assert sees and line.startswith("sees the agent") and "phase 3" in line
    assert first_phase_at([0.1, 0.5, 0.92], 0.9) == 3 and first_phase_at([0.1], 0.9) is None
    sees, line = verdict(readouts([0.01, 0.03, 0.16, 0.53]), gain=300.0)  # PixelMaze2's rise in the issue
    assert sees and line.startswith("still learning")
    sees, line = verdict(readouts([0.05, -0.02, -0.03, -0.03], kl=0.01), gain=4.0)  # the UMaze in the issue
    assert not sees and line.startswith("blind") and "lower representation.beta" in line and "4 nats" in line
    sees, line = verdict(readouts([0.39, 0.45, 0.38, 0.38]), gain=300.0)  # flat, but a code would pay: no size hint
    assert not sees and "larger in the frame" not in line and "beta" not in line
    assert line.endswith("try representation.likelihood:gaussian_learned")
    sees, line = verdict(readouts([0.39, 0.45, 0.38, 0.38]), gain=300.0, likelihood="gaussian_learned")
    assert not sees and "likelihood:gaussian_learned" not in line and "--seed 1" in line


def test_blind_phases_needs_three_phases_in_a_row_under_one_nat() -> None:
    assert blind_phases([0.9, 0.5, 0.2]) and blind_phases([30.0, 0.9, 0.5, 0.2])
    assert not blind_phases([0.5, 0.2]) and not blind_phases([0.5, 1.5, 0.2]) and not blind_phases([0.5, 0.2, float("nan")])


def test_learned_gaussian_likelihood_learns_its_std() -> None:
    vae = ConvBetaVAE(32, 2, (8, 16), (32,), likelihood="gaussian_learned", gaussian_std=0.1)
    assert vae.log_std is not None and vae.log_std.requires_grad
    x, z = np.full((2, 3, 32, 32), 0.5, np.float32), np.zeros((2, 2), np.float32)
    import torch

    ll = vae.log_likelihood(torch.from_numpy(x), torch.from_numpy(z))
    mean = torch.sigmoid(vae.decoder_output(torch.from_numpy(z)))
    expected = -0.5 * ((torch.from_numpy(x) - mean) ** 2 / 0.01 + np.log(2 * np.pi * 0.01)).flatten(1).sum(1)
    assert torch.allclose(ll, expected, rtol=1e-5)
    ll.sum().backward()
    assert vae.log_std.grad is not None and vae.log_std.grad != 0
    assert "log_std" not in dict(ConvBetaVAE(32, 2, (8, 16), (32,)).named_parameters())  # the others keep theirs


def test_check_flags_a_blind_env_and_exits_1(capsys: pytest.CaptureFixture[str], tmp_path: Any) -> None:
    argv = [CONSTANT_ID, "-params", *TINY_PARAMS, "--phases", "2", "--pool", "100", "--held-out", "40"]
    assert main([*argv, "--json", str(tmp_path / "check.json")]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("blind: held-out 10-NN R²") and "a code can gain only 0 nats" in out[-1]
    assert out[-3].startswith("latent scale: ") and out[-2].startswith("the latent reward against the env's success")
    assert [line.split("|")[1].strip() for line in out if line.startswith("| ")][1:] == ["1", "2"]
    assert '"sees": false' in (tmp_path / "check.json").read_text()


def test_check_reads_random_rollouts_of_an_env_without_valid_states(capsys: pytest.CaptureFixture[str]) -> None:
    argv = [PLAIN_ID, "-params", *TINY_PARAMS, "--phases", "1", "--pool", "100", "--held-out", "40"]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "PlainFrameEnv is not a PixelEnv (no sample_valid_states): frames of random-action rollouts" in out
    assert main([*argv, "--env-kwargs", "with_state:False"]) == 2
    assert "info has no 'state'" in capsys.readouterr().err


def test_check_gives_one_line_and_exit_2_on_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sb3_drag/NoSuchEnv-v0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--gym-packages" in err
    assert main(["sb3_drag/PixelMaze1-v0", "--phases", "0"]) == 2
    assert "--phases must be >= 1" in capsys.readouterr().err
    assert main(["sb3_drag/PixelMaze1-v0", "-params", "representation.bta:1"]) == 2
    assert "did you mean 'beta'" in capsys.readouterr().err


@pytest.mark.slow
def test_check_sees_the_agent_on_pixelmaze1_at_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    # seed 1: R² 0.96 at phase 6 in the screen; seed 0 stays at 0.16 for 6 phases and reads "blind", though
    # RL learns on it (benchmarks/results/representation-screen/README.md: the check is stricter than RL there)
    assert main(["sb3_drag/PixelMaze1-v0", "--phases", "6", "--seed", "1"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith(("sees the agent", "still learning"))


def _train(representation: Representation, steps: int) -> list[warnings.WarningMessage]:
    env = LatentGoalWrapper(
        make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": 32}), representation, seed=0
    )
    model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, buffer_size=2000, learning_starts=100, seed=0)
    callback = RepresentationCallback(representation, RepresentationSchedule(every=100), n_shift_states=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.learn(steps, callback=callback)
    return [w for w in caught if issubclass(w.category, BlindRepresentationWarning)]


def test_training_warns_once_on_a_blind_representation_and_not_on_a_seeing_one() -> None:
    # the tiny VAE's KL stays under 1 nat for its first phases: the warning, once, after the third
    blind = Representation(method="rig", seed=0, **TINY_YML_REPRESENTATION)
    caught = _train(blind, 600)
    assert len(caught) == 1 and blind.n_phases >= 4
    message = str(caught[0].message)
    assert "python -m sb3_drag.check sb3_drag/PixelMaze1-v0" in message and "\n" not in message
    # a faster VAE with a cheap KL codes more than 1 nat from its second phase: no warning
    seeing = Representation(method="rig", seed=0, **{**TINY_YML_REPRESENTATION, "n_epochs": 2, "beta": 0.01, "vae_lr": 3e-3})
    assert _train(seeing, 600) == [] and seeing.n_phases >= 4


def test_training_logs_the_latent_scale_and_warns_once_when_the_radius_is_far_from_delta() -> None:
    """A radius of 1000 latent units is far from δ in any latent units: one warning naming δ's latent radius."""
    seeing = {**TINY_YML_REPRESENTATION, "n_epochs": 2, "beta": 0.01, "vae_lr": 3e-3}  # over 1 nat from phase 2
    representation = Representation(method="rig", seed=0, **seeing)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": 32})
    env = LatentGoalWrapper(venv, representation, seed=0, distance_threshold=1000.0)
    model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, buffer_size=2000, learning_starts=100, seed=0)
    callback = RepresentationCallback(representation, RepresentationSchedule(every=100), n_shift_states=200)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.learn(600, callback=callback)
    radius = [w for w in caught if issubclass(w.category, SuccessRadiusWarning)]
    assert len(radius) == 1 and representation.n_phases >= 4 and "\n" not in str(radius[0].message)
    stats = callback.last_stats  # the last phase's scale, computed again here from its acting latents
    states = np.asarray(venv.env_method("sample_valid_states", 200, 0, indices=[0])[0])
    frames = venv.env_method("render_states", states, indices=[0])[0]
    assert stats["latent_scale"] == pytest.approx(latent_scale(representation.encode(frames), states))
    delta = venv.get_attr("success_threshold", indices=[0])[0]
    assert stats["delta_in_latent_units"] == pytest.approx(delta * stats["latent_scale"])
    assert "latent_reward.distance_threshold 1000 is" in str(radius[0].message)


def test_match_success_radius_sets_the_radius_to_delta_in_latent_units_and_a_checkpoint_keeps_it() -> None:
    """With ``match_success_radius`` the radius follows δ in the last seeing phase's latent units, and is not warned about."""
    seeing = {**TINY_YML_REPRESENTATION, "n_epochs": 2, "beta": 0.01, "vae_lr": 3e-3}  # over 1 nat from phase 2
    representation = Representation(method="rig", seed=0, **seeing)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": 32})
    env = LatentGoalWrapper(venv, representation, seed=0, distance_threshold=1000.0, match_success_radius=True)
    model = TD3("MultiInputPolicy", env, replay_buffer_class=DRAGBuffer, buffer_size=2000, learning_starts=100, seed=0)
    callback = RepresentationCallback(representation, RepresentationSchedule(every=100), n_shift_states=200)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.learn(600, callback=callback)
    stats = callback.last_stats
    assert stats["kl"] >= 1.0 and representation.n_phases >= 4
    assert env.distance_threshold == stats["delta_in_latent_units"] == stats["distance_threshold"] < 1000.0
    assert not any(issubclass(w.category, SuccessRadiusWarning) for w in caught)
    rebuilt = LatentGoalWrapper(venv, representation, seed=0, distance_threshold=1000.0, match_success_radius=True)
    rebuilt.load_state_dict(env.state_dict())
    assert rebuilt.distance_threshold == env.distance_threshold  # a resumed run rewards at the matched radius
    unmatched = RepresentationCallback(representation, n_shift_states=0)
    with pytest.raises(ValueError, match="match_success_radius needs the latent scale"):
        TD3("MultiInputPolicy", rebuilt, replay_buffer_class=DRAGBuffer, buffer_size=2000, seed=0).learn(1, callback=unmatched)


def test_the_radius_warning_waits_for_three_phases_off_and_comes_once() -> None:
    callback = RepresentationCallback(Representation(method="rig", seed=0, **TINY_YML_REPRESENTATION))
    callback.latent_env = type("Wrapper", (), {"distance_threshold": 0.45})()  # type: ignore[assignment]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for matched in (1.6, 1.6, 0.5, 1.6, 1.6):  # within 2x at the third phase: three off in a row only at the fifth
            callback._warn_if_radius_off(4.0, matched)
        assert caught == []
        for matched in (1.6, 0.2, 0.2, 0.2):  # the sixth phase: three off; then it never repeats
            callback._warn_if_radius_off(4.0, matched)
    assert len(caught) == 1 and "try -params latent_reward.distance_threshold:1.6" in str(caught[0].message)
    restored = RepresentationCallback(Representation(method="rig", seed=0, **TINY_YML_REPRESENTATION))
    restored.load_state_dict(callback.state_dict())
    assert restored.warned_radius and restored.recent_matched_radii == [0.2, 0.2, 0.2]


def test_blind_warning_state_survives_a_checkpoint() -> None:
    callback = RepresentationCallback(Representation(method="rig", seed=0, **TINY_YML_REPRESENTATION))
    callback.recent_kls, callback.warned_blind = [0.5, 0.2], True
    restored = RepresentationCallback(Representation(method="rig", seed=0, **TINY_YML_REPRESENTATION))
    restored.load_state_dict(callback.state_dict())
    assert restored.recent_kls == [0.5, 0.2] and restored.warned_blind
