"""Torch thread counts: one thread for small-batch inference, ``phase_threads`` for phases, the CLI defaults."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback, RepresentationSchedule
from sb3_drag.checks import UsageError
from sb3_drag.zoo.cli.arguments import parse_args
from sb3_drag.threads import SMALL_BATCH, oversubscription_warning, torch_threads

SIZE = 48
TINY_REP = dict(image_size=SIZE, channels=(8, 16, 32), dense=(64,), train_size=100, batch_size=50, n_epochs=1)


@pytest.fixture
def two_threads():
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(previous)


def record_threads(module: torch.nn.Module) -> list[int]:
    """Torch's thread count at every forward call of ``module``."""
    seen: list[int] = []
    module.register_forward_pre_hook(lambda *_: seen.append(torch.get_num_threads()))
    return seen


def test_torch_threads_sets_and_restores(two_threads) -> None:
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == 2
    with pytest.raises(RuntimeError), torch_threads(1):
        raise RuntimeError("restored on errors too")
    assert torch.get_num_threads() == 2
    with torch_threads(None):
        assert torch.get_num_threads() == 2


def test_small_batches_encode_on_one_thread_large_ones_on_all(two_threads) -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)
    seen = record_threads(rep.ema_encoder)
    rep.encode(np.zeros((SMALL_BATCH, SIZE, SIZE, 3), np.uint8))
    rep.encode(np.zeros((SMALL_BATCH + 1, SIZE, SIZE, 3), np.uint8))
    assert seen == [1, 2]
    assert torch.get_num_threads() == 2


@pytest.mark.parametrize(
    "load, threads, warns", [(0.1, 2, False), (1.0, 1, False), (1.0, 2, True), (3.0, 1, False), (2.0, 2, True)]
)
def test_oversubscription_warning(load: float, threads: int, warns: bool) -> None:
    message = oversubscription_warning(threads, cores=2, load=load)
    assert (message is not None) == warns
    if warns:
        assert "--num-threads 1 --phase-threads 1" in message


def test_phase_runs_with_phase_threads(two_threads) -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": SIZE})
    model = TD3(
        "MultiInputPolicy", LatentGoalWrapper(venv, rep, seed=0), replay_buffer_class=DRAGBuffer, seed=0,
        learning_starts=200, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[8]),
    )  # fmt: skip
    seen = record_threads(rep.vae)
    torch.set_num_threads(1)
    model.learn(
        201, callback=RepresentationCallback(rep, RepresentationSchedule(every=500), n_shift_states=0, phase_threads=2)
    )
    assert seen and set(seen) == {2}, "every VAE step of the phase runs on phase_threads"
    assert torch.get_num_threads() == 1, "the agent's count is restored after the phase"


@pytest.mark.parametrize(
    "flags, expected",
    [([], (1, 1)), (["--num-threads", "2"], (2, 2)), (["--phase-threads", "3"], (1, 3)),
     (["--num-threads", "1", "--phase-threads", "1"], (1, 1))],
)  # fmt: skip
def test_thread_defaults(flags: list[str], expected: tuple[int, int]) -> None:
    assert parse_args(flags).thread_counts() == expected


@pytest.mark.parametrize("flag", ["--num-threads", "--phase-threads"])
def test_bad_thread_counts_are_usage_errors(flag: str) -> None:
    with pytest.raises(UsageError, match=f"{flag} must be -1"):
        parse_args([flag, "0"])
