"""Shared test settings: headless MuJoCo and single-threaded torch (CI has 2 cores)."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import torch  # noqa: E402

torch.set_num_threads(1)

import shutil  # noqa: E402
import tempfile  # noqa: E402

import pytest  # noqa: E402

from sb3_drag.envs.frame_cache import CACHE_ENV_VAR  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def frame_cache_of_this_session():
    """The MuJoCo envs' frame cache in a temporary folder (train.py subprocesses included), not the user's."""
    if CACHE_ENV_VAR in os.environ:  # the caller's choice (e.g. off)
        yield
        return
    folder = tempfile.mkdtemp(prefix="sb3_drag_frames_")
    os.environ[CACHE_ENV_VAR] = folder
    yield
    del os.environ[CACHE_ENV_VAR]
    shutil.rmtree(folder, ignore_errors=True)
