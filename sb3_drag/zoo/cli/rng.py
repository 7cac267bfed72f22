"""Global random-generator states (python, numpy, torch, the action space) for exact resumes."""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import torch
from gymnasium import spaces


def capture_rng(action_space: spaces.Space) -> dict[str, Any]:
    """The states of every random generator a training step draws from.

    SB3 seeds these once at construction and ``Model.load`` re-seeds them, so a resume must
    put them back after loading. The action space's generator draws the random warm-up actions.

    :param action_space: the model's action space
    """
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        "action_space": action_space.np_random.bit_generator.state,
    }


def restore_rng(state: dict[str, Any], action_space: spaces.Space) -> None:
    """Put back the states of :func:`capture_rng`.

    :param state: what :func:`capture_rng` returned
    :param action_space: the model's action space
    """
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if state["cuda"] is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    action_space.np_random.bit_generator.state = state["action_space"]
