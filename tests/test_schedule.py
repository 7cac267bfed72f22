"""RepresentationSchedule and when RepresentationCallback runs its first phase."""

from __future__ import annotations

import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_drag import DRAGBuffer, LatentGoalWrapper, Representation, RepresentationCallback, RepresentationSchedule

SIZE = 48
TINY_REP = dict(image_size=SIZE, channels=(8, 16, 32), dense=(64,), train_size=100, batch_size=50, n_epochs=1)


def test_paper_schedule_steps() -> None:
    schedule = RepresentationSchedule(every=5000, until=300_000, every_after=10_000, first=5000)
    assert [schedule.next_after(s) for s in (0, 4999, 5000, 299_999, 300_000, 305_000)] == [5000] * 2 + [
        10_000,
        300_000,
        310_000,
        310_000,
    ]


@pytest.mark.parametrize("first, learning_starts, expected", [(None, 300, 300), (700, 300, 700)])
def test_first_phase_defaults_to_learning_starts(first, learning_starts, expected) -> None:
    rep = Representation(method="rig", seed=0, **TINY_REP)
    venv = make_vec_env("sb3_drag/PixelMaze1-v0", n_envs=1, seed=0, env_kwargs={"image_size": SIZE})
    model = TD3(
        "MultiInputPolicy", LatentGoalWrapper(venv, rep, seed=0), replay_buffer_class=DRAGBuffer, seed=0,
        learning_starts=learning_starts, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[8]),
    )  # fmt: skip
    phases: list[int] = []

    class Recording(RepresentationCallback):
        def run_phase(self) -> dict[str, float]:
            phases.append(self.num_timesteps)
            return {}

    callback = Recording(rep, RepresentationSchedule(every=500, first=first), n_shift_states=0)
    model.learn(expected + 1, callback=callback)
    assert phases == [expected]
