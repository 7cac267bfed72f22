"""Callbacks: the representation phases of Algorithm 1 and success-coverage evaluation."""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from sb3_drag import metrics
from sb3_drag.buffer import DRAGBuffer
from sb3_drag.envs.base import check_reset_info, check_state_info, get_pixel_env
from sb3_drag.imagined_goals import record_imagined_goals
from sb3_drag.latent_cache import LatentCache
from sb3_drag.readout import BLIND_KL, BLIND_PHASES, RADIUS_FACTOR, blind_phases, latent_scale, radius_is_off
from sb3_drag.representation import PhaseInterrupted, Representation
from sb3_drag.files import EVALUATIONS_FILE, REPRESENTATION_FILE, atomic_path, write_errors
from sb3_drag.schedule import RepresentationSchedule
from sb3_drag.threads import torch_threads
from sb3_drag.wrappers import LatentGoalWrapper


class BlindRepresentationWarning(UserWarning):
    """The representation's latents carry almost nothing about the frames (its KL stayed near 0)."""


class SuccessRadiusWarning(UserWarning):
    """The latent reward's radius is far from the env's success radius δ in the acting latent units."""


#: k of the trustworthiness logged at evaluation (paper D.2)
TRUSTWORTHINESS_NEIGHBORS = 5
#: evaluation start seeds are kept apart from the goal-set seed
START_SEED_OFFSET = 1_000_000


class RepresentationCallback(BaseCallback):
    """Runs a representation phase (Alg. 1, lines 7-17) on the paper's schedule.

    Paper: Castanet et al. 2025 (arXiv 2505.17830), Alg. 1 and App. A.2.1.

    At the end of a rollout (before the gradient updates) when a phase is due: draws frames
    from the :class:`~sb3_drag.DRAGBuffer`, calls ``representation.train_phase``, re-encodes
    the buffer (``refresh_latents``) and the current observations, logs ``representation/*``
    and the embedding shift of the current encoder on fixed valid states (paper D.1), and
    saves the representation to ``save_path/representation.pt`` (and at phases 1, 2, 4, ... its
    decoded prior draws to ``imagined_goals.npz``, :mod:`sb3_drag.imagined_goals`). When the mean KL
    of :data:`~sb3_drag.readout.BLIND_PHASES` phases in a row stays below
    :data:`~sb3_drag.readout.BLIND_KL` nat (a blind representation, :mod:`sb3_drag.readout`), it
    warns once, in one line (:class:`BlindRepresentationWarning`). On the fixed valid states it also logs
    the acting latents' scale (``representation/latent_scale``, latent units per state unit between nearby
    states) and the env's δ in those units (``representation/delta_in_latent_units``), and warns once when
    the latent reward's ``distance_threshold`` stays more than :data:`~sb3_drag.readout.RADIUS_FACTOR` off
    it for :data:`~sb3_drag.readout.BLIND_PHASES` phases that were not blind (:class:`SuccessRadiusWarning`):
    the agent is then rewarded for another success than the one the coverage counts. With the wrapper's
    ``match_success_radius`` it sets the radius to δ in latent units instead, after each phase that was
    not blind; ``representation/distance_threshold`` logs the radius in use.

    :param representation: the representation shared with the LatentGoalWrapper
    :param schedule: phase schedule (default: the paper's)
    :param save_path: folder where ``representation.pt`` is written after every phase
    :param n_shift_states: valid states used for the embedding-shift metric and the latent scale (0 disables both)
    :param phase_threads: torch threads during a phase and the buffer refresh (large batches);
        ``None`` keeps the process's count (:mod:`sb3_drag.threads`)
    :param should_stop: checked between the steps of a phase and the chunks of the buffer refresh
        (``train.py``: a signal). When it
        returns true the phase stops, the representation and numpy's global RNG are put back as
        they were before it, the rest of the rollout end (the phase, then the rollout's gradient
        updates) is kept in :attr:`pending_updates` and ``on_interrupt`` is called; a callback
        restored from that state finishes it when training starts, so a resumed run is exact
    :param on_interrupt: called after an interrupted phase (``train.py`` writes its checkpoint)
    :param verbose: 1 prints a line per phase
    """

    model: OffPolicyAlgorithm  # the buffer's phases need SB3's off-policy algorithms

    def __init__(
        self,
        representation: Representation,
        schedule: RepresentationSchedule | None = None,
        save_path: str | None = None,
        n_shift_states: int = 1000,
        phase_threads: int | None = None,
        should_stop: Callable[[], bool] | None = None,
        on_interrupt: Callable[[], None] | None = None,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.representation = representation
        self.schedule = schedule if schedule is not None else RepresentationSchedule()
        self.save_path = save_path
        self.n_shift_states = n_shift_states
        if phase_threads is not None and phase_threads < 1:
            raise ValueError(f"phase_threads must be >= 1 or None, got {phase_threads}")
        self.phase_threads = phase_threads
        self.should_stop = should_stop
        self.on_interrupt = on_interrupt
        #: gradient steps owed by a rollout whose phase was interrupted (``None``: nothing pending)
        self.pending_updates: int | None = None
        self.next_phase = self.schedule.next_after(0)
        self._restored = False
        self.last_stats: dict[str, float] = {}
        #: the mean KL of the last phases, and whether the blind warning was given
        self.recent_kls: list[float] = []
        self.warned_blind = False
        #: the env's δ in latent units at the last phases, and whether the radius warning was given
        self.recent_matched_radii: list[float] = []
        self.warned_radius = False
        self._shift_frames: np.ndarray | None = None
        self._shift_states: np.ndarray | None = None
        self._env_delta: float | None = None

    def _init_callback(self) -> None:
        buffer = self.model.replay_buffer
        if not isinstance(buffer, DRAGBuffer) or not buffer.pixel_mode:
            raise ValueError(
                "RepresentationCallback needs the model's replay buffer to be a DRAGBuffer on a LatentGoalWrapper env: "
                "pass replay_buffer_class=DRAGBuffer and env=LatentGoalWrapper(venv, representation)"
            )
        if buffer.representation is not self.representation:
            raise ValueError("RepresentationCallback got a different Representation than the env's LatentGoalWrapper")
        self.schedule = self.schedule.resolved(self.model.learning_starts)
        self.buffer = buffer
        self.latent_env: LatentGoalWrapper = buffer.latent_wrapper
        self.latent_env.goal_strategy.attach_latent_sampler(buffer.sample_latents)
        if not self._restored:  # self.num_timesteps is only set after _init_callback
            self.next_phase = self.schedule.next_after(self.model.num_timesteps)
        if self.latent_env.match_success_radius and self.n_shift_states == 0:
            raise ValueError(
                "latent_reward.match_success_radius needs the latent scale on valid states: give the RepresentationCallback "
                "n_shift_states > 0"
            )
        if self.n_shift_states > 0:
            states = self.latent_env.venv.env_method("sample_valid_states", self.n_shift_states, 0, indices=[0])[0]
            self._shift_frames = self.latent_env.venv.env_method("render_states", states, indices=[0])[0]
            self._shift_states = np.asarray(states, np.float64)
            self._env_delta = float(self.latent_env.venv.get_attr("success_threshold", indices=[0])[0])

    def _on_training_start(self) -> None:
        if self.pending_updates is None:
            return
        if self._interruptible_phase():  # the interrupted rollout end: its phase, then its updates
            updates, self.pending_updates = self.pending_updates, None
            if updates > 0:
                self.model.train(gradient_steps=updates, batch_size=self.model.batch_size)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        for key, value in self.latent_env.goal_stats.items():
            self.logger.record_mean(key, value)
        if self.num_timesteps < self.next_phase or self.buffer.size() == 0:
            return
        if not self._interruptible_phase():
            updates = self.model.gradient_steps
            if updates < 0:  # SB3: as many updates as steps in the rollout
                updates = int(self.locals["num_collected_steps"]) * self.model.n_envs
            self.pending_updates = updates if self.num_timesteps > self.model.learning_starts else 0
            if self.on_interrupt is not None:
                self.on_interrupt()

    def _interruptible_phase(self) -> bool:
        """Run the due phase; ``False`` when ``should_stop`` interrupted it (state as before it)."""
        numpy_state = np.random.get_state()
        try:
            self.run_phase()
        except PhaseInterrupted:
            np.random.set_state(numpy_state)  # the frames it drew
            return False
        self.next_phase = self.schedule.next_after(self.num_timesteps)
        return True

    def run_phase(self) -> dict[str, float]:
        """One representation phase, buffer refresh and logging; returns the phase statistics."""
        shift_frames = self._shift_frames
        before = self.representation.encode_current(shift_frames) if shift_frames is not None else None
        start = time.perf_counter()
        # an interrupted or failed refresh keeps the buffer as it was: the phase is undone with it
        with torch_threads(self.phase_threads), self.representation.restored_on_error():
            stats = dict(self.representation.train_phase(self.buffer.sample_images, self.should_stop))
            if not self.buffer.refresh_latents(self.should_stop):
                raise PhaseInterrupted(
                    f"the buffer refresh after representation phase {self.representation.n_phases + 1} was interrupted"
                )
        # SB3 has no setter for the observation the next step acts on: it must be in the new latent space
        self.model._last_obs = self.latent_env.reencode()  # type: ignore[assignment]
        if before is not None and shift_frames is not None:
            after = self.representation.encode_current(shift_frames)
            stats["embedding_shift"] = metrics.embedding_shift(before, after)
            stats["embedding_shift_relative"] = metrics.relative_embedding_shift(before, after)
            stats.update(self._latent_scale_stats(shift_frames))
        matched = stats.get("delta_in_latent_units")
        seeing = stats["kl"] >= BLIND_KL  # a blind phase's scale means nothing
        if matched is not None and seeing and self.latent_env.match_success_radius:
            self.latent_env.distance_threshold = matched
        stats["distance_threshold"] = self.latent_env.distance_threshold
        for key, value in stats.items():
            self.logger.record(f"representation/{key}", value)
        if self.save_path is not None:
            os.makedirs(self.save_path, exist_ok=True)
            with write_errors(
                f"{REPRESENTATION_FILE} after phase {self.representation.n_phases} in {self.save_path!r}",
                "the previous file is kept",
            ):
                self.representation.save(os.path.join(self.save_path, REPRESENTATION_FILE))
            record_imagined_goals(self.save_path, self.representation, self.num_timesteps)  # phases 1, 2, 4, ...
        if self.verbose:
            print(self._phase_line(stats, time.perf_counter() - start), flush=True)
        self.last_stats = stats
        self._warn_if_blind(stats["kl"])
        if matched is not None and seeing:
            self._warn_if_radius_off(stats["latent_scale"], matched)
        return stats

    def _latent_scale_stats(self, shift_frames: np.ndarray) -> dict[str, float]:
        """The acting latents' scale on the fixed valid states (:func:`~sb3_drag.readout.latent_scale`), and δ in latent units."""
        assert self._shift_states is not None and self._env_delta is not None
        scale = latent_scale(self.representation.encode(shift_frames), self._shift_states)
        if not scale > 0:  # NaN or 0: the latents do not move with the state (the blind warning's case)
            return {"latent_scale": scale}
        return {"latent_scale": scale, "delta_in_latent_units": self._env_delta * scale}

    def _warn_if_radius_off(self, scale: float, matched: float) -> None:
        """Warn once, in one line, when the radius was off δ in latent units for the last :data:`BLIND_PHASES` phases."""
        threshold = self.latent_env.distance_threshold
        self.recent_matched_radii = [*self.recent_matched_radii, matched][-BLIND_PHASES:]
        recent = self.recent_matched_radii
        if self.warned_radius or len(recent) < BLIND_PHASES or not all(radius_is_off(threshold, m) for m in recent):
            return
        self.warned_radius = True
        message = (
            f"the latent reward's radius latent_reward.distance_threshold {threshold:g} is {threshold / scale:.3g} state units, "
            f"but the env's success radius δ is {matched:.3g} latent units (latent scale {scale:.3g} on valid states, phase "
            f"{self.representation.n_phases}; more than {RADIUS_FACTOR:g}x off for {BLIND_PHASES} phases): the agent is "
            f"rewarded for another success than the coverage counts; try -params latent_reward.distance_threshold:{matched:.2g} "
            f"(docs/representation-check.md)"
        )
        warnings.warn_explicit(message, SuccessRadiusWarning, "sb3_drag.RepresentationCallback", 0, "sb3_drag.callbacks")

    def _warn_if_blind(self, kl: float) -> None:
        """Warn once, in one line, when the last :data:`BLIND_PHASES` phases were blind."""
        self.recent_kls = [*self.recent_kls, kl][-BLIND_PHASES:]
        if self.warned_blind or not blind_phases(self.recent_kls):
            return
        self.warned_blind = True
        # the base env's spec: a wrapper's ``spec`` would cache itself into the env state a checkpoint holds
        spec = getattr(self.latent_env.venv.get_attr("unwrapped", indices=[0])[0], "spec", None)
        env_id = getattr(spec, "id", None) or "ENV_ID"
        kls = ", ".join(f"{k:.2g}" for k in self.recent_kls)
        message = (
            f"the representation looks blind: its KL stayed below {BLIND_KL:g} nat for {BLIND_PHASES} phases ({kls} nats, "
            f"up to phase {self.representation.n_phases}), so its latents tell apart fewer than ~3 kinds of frame; unless it "
            f"escapes in the next phases (some maze runs do) the agent cannot learn from them: run "
            f"`python -m sb3_drag.check {env_id}` (docs/representation-check.md)"
        )
        # one line: no source line is shown for this location
        warnings.warn_explicit(message, BlindRepresentationWarning, "sb3_drag.RepresentationCallback", 0, "sb3_drag.callbacks")

    def _phase_line(self, stats: dict[str, float], seconds: float) -> str:
        """One line per phase: number, step, duration (with the buffer refresh), loss, ESS, relative shift."""
        shift = stats.get("embedding_shift_relative")
        return (
            f"== Representation phase {self.representation.n_phases} at step {self.num_timesteps}: {seconds:.1f} s "
            f"(networks {stats['phase_time']:.1f} s, then the buffer re-encoded), loss {stats['loss']:.4g}, ESS {stats['ess']:.0f} of {self.representation.config.batch_size}"
            + ("" if shift is None else f", embedding shift {shift:.3g} x the latent spread")
        )

    def state_dict(self) -> dict[str, Any]:
        """Schedule position and an interrupted rollout end (the representation is checkpointed on its own)."""
        return {
            "next_phase": self.next_phase,
            "schedule": asdict(self.schedule),
            "pending_updates": self.pending_updates,
            "recent_kls": self.recent_kls,
            "warned_blind": self.warned_blind,
            "recent_matched_radii": self.recent_matched_radii,
            "warned_radius": self.warned_radius,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_phase = int(state["next_phase"])
        self.pending_updates = state.get("pending_updates")
        self.recent_kls = [float(k) for k in state.get("recent_kls", [])]  # older checkpoints: none
        self.warned_blind = bool(state.get("warned_blind", False))
        self.recent_matched_radii = [float(r) for r in state.get("recent_matched_radii", [])]
        self.warned_radius = bool(state.get("warned_radius", False))
        self._restored = True


class EvaluationInterrupted(RuntimeError):
    """Raised inside :meth:`CoverageEvalCallback.rollout_goals` when its ``should_stop`` returns true."""


class CoverageEvalCallback(BaseCallback):
    """Success coverage on a fixed set of valid goal states (paper §4, metric of SVGG).

    Paper: Castanet et al. 2025 (arXiv 2505.17830), §4: SC(π) = 1/|Ĝ| Σ_g E[max_t 1[||s_t - g|| < δ]].

    Every ``eval_freq`` agent steps, each of the ``n_goals`` goal states (rendered once, when
    training starts) is encoded with the EMA encoder and given as the desired goal; the
    deterministic policy runs from the start distribution for the env's horizon T; a goal counts
    as reached when the **true** state comes within the env's ``success_threshold`` at any step,
    and its episode ends there. Goals are evaluated in batches of ``eval_env.num_envs``; a batch
    ends when all its episodes have (one env is the cheapest where frames are slow, the arm). Logs ``eval/success_coverage`` and the trustworthiness (k = 5) of the
    goal encodings w.r.t. the true states and the pixels (when K > 10); writes rl-zoo's ``evaluations.npz``
    (``timesteps``, ``results``, ``ep_lengths``, ``successes`` per goal, plus ``goal_states`` and
    the run's ``env``, ``method`` and ``seed``, so that ``python -m sb3_drag.plots`` reads a folder of the Python API).

    :param eval_env: a VecEnv of the *pixel* env (not latent-wrapped); more envs = larger batches
    :param representation: the representation used by the agent
    :param n_goals: number K of evaluation goals (paper: 1000)
    :param eval_freq: evaluate at every multiple of this many agent steps (<= 0 disables periodic evaluation)
    :param goal_seed: seed of the goal set and of the evaluation start states
    :param first_eval: step of an extra first evaluation before ``eval_freq`` (a number within
        minutes); ``None``: rl-zoo's grid only
    :param log_path: folder for ``evaluations.npz``
    :param best_model_save_path: folder for ``best_model.zip``
    :param deterministic: deterministic policy (paper: yes)
    :param should_stop: checked before every evaluation step (``train.py``: a signal). When it
        returns true the evaluation is dropped and stays due: it runs when training starts
        again (a resumed run), on the agent as it is then. The evaluation never touches the
        training envs or RNGs, so training stays exact.
    :param verbose: 1 prints a line per evaluation
    """

    def __init__(
        self,
        eval_env: VecEnv,
        representation: Representation,
        n_goals: int = 1000,
        eval_freq: int = 10_000,
        goal_seed: int = 0,
        first_eval: int | None = None,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = True,
        should_stop: Callable[[], bool] | None = None,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        if n_goals < 1:
            raise ValueError(f"n_goals must be >= 1, got {n_goals}")
        if first_eval is not None and first_eval < 1:
            raise ValueError(f"first_eval must be >= 1 or None, got {first_eval}")
        if isinstance(eval_env, LatentGoalWrapper) or tuple(eval_env.observation_space.shape or ()) != tuple(
            representation.image_shape
        ):
            raise ValueError(
                f"CoverageEvalCallback needs a VecEnv of pixel frames {tuple(representation.image_shape)} "
                f"(not latent-wrapped), got observation space {eval_env.observation_space}"
            )
        self.eval_env = eval_env
        self.representation = representation
        self.n_goals = n_goals
        self.eval_freq = eval_freq
        self.goal_seed = goal_seed
        self.log_path = log_path
        self.best_model_save_path = best_model_save_path
        self.deterministic = deterministic
        self.should_stop = should_stop
        pixel_env = get_pixel_env(eval_env)
        self._env_name = type(pixel_env).__name__
        self._env_id = pixel_env.spec.id if pixel_env.spec is not None else ""
        self.threshold = float(pixel_env.success_threshold)
        self.horizon = int(pixel_env.horizon)
        self.goal_states = np.asarray(eval_env.env_method("sample_valid_states", n_goals, goal_seed, indices=[0])[0])
        self._goal_frames: np.ndarray | None = None  # rendered when training starts, not at construction
        self.first_eval = first_eval
        self.next_eval = self._next_eval_after(0)
        self._restored = False
        self.best_coverage = -np.inf
        self.timesteps: list[int] = []
        self.successes: list[np.ndarray] = []
        self.ep_lengths: list[np.ndarray] = []
        self.last_coverage = float("nan")

    @staticmethod
    def evaluation_bytes(n_goals: int, frame_shape: tuple[int, ...]) -> int:
        """Bytes an evaluation of ``n_goals`` goals takes, in order of magnitude (to check
        ``n_goals`` before the goals are drawn): the goal frames (uint8) and their float32 copy,
        and scikit-learn's n x n distances and neighbour ranks of the trustworthiness (8 bytes each).

        :param n_goals: the number of goals K
        :param frame_shape: the frame's shape (H, W, 3)
        """
        return n_goals * 5 * int(np.prod(frame_shape)) + 2 * 8 * n_goals**2

    @property
    def goal_frames(self) -> np.ndarray:
        """The frames of the goal states, uint8 (K, H, W, 3) (:meth:`render_goals`)."""
        return self.render_goals()

    def render_goals(self) -> np.ndarray:
        """Render the goal states once (when training starts, or at first use) and return their frames."""
        if self._goal_frames is None:
            self._goal_frames = np.asarray(self.eval_env.env_method("render_states", self.goal_states, indices=[0])[0])
        return self._goal_frames

    def _next_eval_after(self, step: int) -> int:
        """The first evaluation step after ``step``: ``first_eval``, then the multiples of ``eval_freq``."""
        if self.eval_freq <= 0:
            return 0
        if self.first_eval is not None and step < self.first_eval < self.eval_freq:
            return self.first_eval
        return (step // self.eval_freq + 1) * self.eval_freq

    def _init_callback(self) -> None:
        if not self._restored:  # a loaded model goes on from its step: no evaluation at once
            self.next_eval = self._next_eval_after(self.model.num_timesteps)
        self.render_goals()  # in learn()'s set-up, not at construction (train.py: a signal there exits at once)

    def _on_training_start(self) -> None:
        self._on_step()  # an evaluation that a signal interrupted before the checkpoint

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.num_timesteps >= self.next_eval:
            try:
                self.evaluate()
            except EvaluationInterrupted:
                return True  # still due
            self.next_eval = self._next_eval_after(self.num_timesteps)
        return True

    def load_evaluations(self, path: str | os.PathLike[str] | None = None) -> None:
        """Continue the coverage history in ``evaluations.npz`` (default: the one in ``log_path``).

        For a run continued from Python (``TD3.load``, ``load_replay_buffer``,
        ``Representation.load``): later evaluations are appended to the saved ones, the best
        coverage carries over, and the next evaluation is the one after the last saved step.

        :param path: the ``evaluations.npz`` of the run
        :raises ValueError: when it was written for another goal set (``n_goals``, ``goal_seed`` or env)
        """
        if path is None:
            if self.log_path is None:
                raise ValueError("load_evaluations() needs a path, or a callback with log_path")
            path = os.path.join(self.log_path, EVALUATIONS_FILE)
        with np.load(path) as data:
            goal_states = data["goal_states"]
            if goal_states.shape != self.goal_states.shape or not np.allclose(goal_states, self.goal_states):
                raise ValueError(
                    f"{os.fspath(path)!r} holds another goal set ({len(goal_states)} goals); build the callback "
                    "with the run's n_goals, goal_seed and env to continue its history"
                )
            self.timesteps = [int(t) for t in data["timesteps"]]
            self.successes = [np.asarray(row, bool) for row in data["successes"]]
            self.ep_lengths = [np.asarray(row) for row in data["ep_lengths"]]
        coverages = [metrics.success_coverage(row) for row in self.successes]
        self.best_coverage = max(coverages, default=-np.inf)
        self.last_coverage = coverages[-1] if coverages else float("nan")
        self.next_eval = self._next_eval_after(self.timesteps[-1] if self.timesteps else 0)
        self._restored = True

    def rollout_goals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the policy once per goal; returns (successes (K,), first-success steps (K,), goal latents).

        :raises EvaluationInterrupted: when ``should_stop`` returns true
        """
        cache = LatentCache(self.representation)  # the episodes' frames repeat: each distinct one is encoded once
        goal_latents = cache.encode(self.goal_frames)
        n_envs = self.eval_env.num_envs
        successes = np.zeros(self.n_goals, bool)
        lengths = np.full(self.n_goals, self.horizon, np.int64)
        for batch, start in enumerate(range(0, self.n_goals, n_envs)):
            index = np.arange(start, start + n_envs) % self.n_goals  # the last batch wraps around
            goals, targets = goal_latents[index], self.goal_states[index]
            # goal k always starts from seed START_SEED_OFFSET + goal_seed + k, whatever the batching
            self.eval_env.seed(START_SEED_OFFSET + self.goal_seed + start)
            frames = np.asarray(self.eval_env.reset())  # pixel frames (checked at construction)
            check_reset_info(self.eval_env, self._env_name)
            count = min(n_envs, self.n_goals - start)  # goals of this batch (the rest wrap around)
            reached = np.zeros(n_envs, bool)
            alive = np.ones(n_envs, bool)  # only the first episode of each env counts
            first = np.full(n_envs, self.horizon, np.int64)
            for t in range(self.horizon):
                if self.should_stop is not None and self.should_stop():
                    raise EvaluationInterrupted(f"the coverage evaluation at step {self.num_timesteps} was interrupted")
                z = cache.encode(frames)
                obs = {"observation": z, "achieved_goal": z, "desired_goal": goals}
                actions, _ = self.model.predict(obs, deterministic=self.deterministic)
                observations, _, dones, infos = self.eval_env.step(actions)
                frames = np.asarray(observations)
                check_state_info(infos[0], self._env_name, "step")
                states = np.stack([info["state"] for info in infos])
                hit = alive & (np.linalg.norm(states - targets, axis=-1) < self.threshold)
                first[hit & ~reached] = t + 1
                reached |= hit
                alive &= ~np.asarray(dones, bool)
                if np.all((reached | ~alive)[:count]):  # every episode of the batch has ended (at its first success)
                    break
            successes[start : start + count] = reached[:count]
            lengths[start : start + count] = first[:count]
        return successes, lengths, goal_latents

    def evaluate(self) -> float:
        """Evaluate now, log, save ``evaluations.npz`` and the best model; returns the coverage."""
        start = time.perf_counter()
        successes, lengths, goal_latents = self.rollout_goals()
        self.logger.record("eval/time", time.perf_counter() - start)  # wall seconds of the rollouts
        coverage = metrics.success_coverage(successes)
        self.timesteps.append(self.num_timesteps)
        self.successes.append(successes)
        self.ep_lengths.append(lengths)
        self.last_coverage = coverage
        self.logger.record("eval/success_coverage", coverage)
        if self.n_goals > 2 * TRUSTWORTHINESS_NEIGHBORS:  # scikit-learn needs k < K / 2
            self.logger.record("eval/trustworthiness_states", metrics.trustworthiness(self.goal_states, goal_latents))
            pixels = self.goal_frames.reshape(self.n_goals, -1).astype(np.float32)
            self.logger.record("eval/trustworthiness_pixels", metrics.trustworthiness(pixels, goal_latents))
        if self.log_path is not None:
            self._save_evaluations(self.log_path)
        if coverage > self.best_coverage:
            self.best_coverage = coverage
            if self.best_model_save_path is not None:
                with atomic_path(os.path.join(self.best_model_save_path, "best_model.zip")) as tmp:
                    self.model.save(tmp)
        if self.verbose:
            print(
                f"== Evaluation at step {self.num_timesteps}: success coverage {coverage:.3f} (best {self.best_coverage:.3f})"
            )
        self.logger.record("time/total_timesteps", self.num_timesteps)  # the csv row has no step column otherwise
        self.logger.dump(self.num_timesteps)
        return coverage

    def _save_evaluations(self, log_path: str) -> None:
        os.makedirs(log_path, exist_ok=True)
        successes = np.array(self.successes, dtype=np.float64)
        model = getattr(self, "model", None)  # none yet when train.py repairs the file before training starts
        with (
            write_errors(f"{EVALUATIONS_FILE} in {log_path!r}", "the previous file is kept"),
            atomic_path(os.path.join(log_path, EVALUATIONS_FILE)) as tmp,
        ):
            np.savez_compressed(  # SB3's keys; compressed, as the 0/1 outcomes shrink ~15x (results are committed)
                tmp,
                timesteps=np.array(self.timesteps),
                results=successes,
                ep_lengths=np.array(self.ep_lengths),
                successes=successes,
                goal_states=self.goal_states,
                # what python -m sb3_drag.plots needs of a run without train.py's args.yml
                env=self._env_id,
                method=self.representation.config.method,
                seed=-1 if model is None or model.seed is None else model.seed,
            )

    def state_dict(self) -> dict[str, Any]:
        """Coverage history and schedule position."""
        return {
            "next_eval": self.next_eval,
            "best_coverage": self.best_coverage,
            "timesteps": list(self.timesteps),
            "successes": [s.copy() for s in self.successes],
            "ep_lengths": [s.copy() for s in self.ep_lengths],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_eval = int(state["next_eval"])
        self.best_coverage = float(state["best_coverage"])
        self.timesteps = list(state["timesteps"])
        self.successes = [np.asarray(s) for s in state["successes"]]
        self.ep_lengths = [np.asarray(s) for s in state["ep_lengths"]]
        if self.successes:
            self.last_coverage = metrics.success_coverage(self.successes[-1])
        self._restored = True
