"""The disk cache of rendered state sets: same frames as rendering, one file per scene and set, robust to bad files."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from sb3_drag.envs.frame_cache import CACHE_ENV_VAR, MIN_CACHED_STATES, FrameCache, cache_dir

XML = "<mujoco><worldbody><geom type='sphere' size='{size}'/></worldbody></mujoco>"


class Renderer:
    """A stand-in for an env's uncached rendering: frames from the states, and a count of the calls."""

    def __init__(self, image_size: int = 8) -> None:
        self.image_size, self.calls = image_size, 0

    def __call__(self, states: np.ndarray) -> np.ndarray:
        self.calls += 1
        values = (np.abs(states).sum(axis=1) * 37 % 256).astype(np.uint8)
        return np.broadcast_to(values[:, None, None, None], (len(states), self.image_size, self.image_size, 3)).copy()


def cache(size: float = 0.1, image_size: int = 8, settings: str = "camera A") -> FrameCache:
    return FrameCache(mujoco.MjModel.from_xml_string(XML.format(size=size)), image_size, settings, [Renderer])


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv(CACHE_ENV_VAR, str(tmp_path / "frames"))
    return tmp_path / "frames"


def states(n: int = MIN_CACHED_STATES, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3))


def test_a_set_is_rendered_once_and_read_back_identical(folder: Path) -> None:
    render, frames_cache = Renderer(), cache()
    first = frames_cache.render(states(), render)
    again = cache().render(states(), render)  # another env of the same scene: another process, later
    assert render.calls == 1 and len(list(folder.glob("*.npy"))) == 1
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, Renderer()(states()))


@pytest.mark.parametrize("other", [dict(size=0.2), dict(image_size=16), dict(settings="camera B")])
def test_a_change_of_model_size_or_settings_renders_anew(folder: Path, other: dict) -> None:
    cache().render(states(), Renderer())
    render = Renderer(other.get("image_size", 8))
    frames = cache(**other).render(states(), render)
    assert render.calls == 1 and len(list(folder.glob("*.npy"))) == 2 and frames.shape[1] == other.get("image_size", 8)


def test_other_states_or_small_sets_or_a_disabled_cache_render(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    render, frames_cache = Renderer(), cache()
    frames_cache.render(states(seed=0), render)
    frames_cache.render(states(seed=1), render)
    frames_cache.render(states(MIN_CACHED_STATES - 1), render)
    frames_cache.render(states(MIN_CACHED_STATES - 1), render)
    assert render.calls == 4 and len(list(folder.glob("*.npy"))) == 2
    monkeypatch.setenv(CACHE_ENV_VAR, "off")
    assert cache_dir() is None
    frames_cache.render(states(seed=0), render)
    assert render.calls == 5


def test_a_damaged_file_is_rendered_again_and_an_unwritable_folder_only_costs_time(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    render, frames_cache = Renderer(), cache()
    expected = frames_cache.render(states(), render)
    (path,) = folder.glob("*.npy")
    path.write_bytes(path.read_bytes()[:100])  # cut short
    np.testing.assert_array_equal(frames_cache.render(states(), render), expected)
    assert render.calls == 2 and np.load(path).shape == expected.shape  # rewritten whole
    blocked = folder.parent / "a_file"
    blocked.write_text("not a folder")
    monkeypatch.setenv(CACHE_ENV_VAR, str(blocked))
    np.testing.assert_array_equal(frames_cache.render(states(), render), expected)
    assert not list(folder.parent.glob("**/*.tmp"))
