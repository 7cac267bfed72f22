"""Pixel environments of sb3_drag and their Gymnasium registration."""

from __future__ import annotations

from sb3_drag.envs.base import EnvContractError, PixelEnv, get_pixel_env
from sb3_drag.envs.registration import register_envs

__all__ = ["EnvContractError", "PixelEnv", "get_pixel_env", "register_envs"]
