"""The weighting plug-ins: the registry, a method registered from test code, and the refactor's
bit-identity with the code before it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

from sb3_drag.representation import (
    Representation,
    RepresentationConfig,
    Weighting,
    methods,
    register_weighting,
    unregister_weighting,
)
from sb3_drag.checks import UsageError
from sb3_drag.representation.methods import BUILTIN_METHODS, LogPx, weighting_class
from sb3_drag.zoo.config import load_experiment_config

REPO = Path(__file__).resolve().parents[1]
S = 32
SMALL = dict(image_size=S, channels=(8, 16), dense=(32,), train_size=40, batch_size=20, n_epochs=2)
#: the last commit before the weighting plug-ins (``Representation`` with its method branches)
BEFORE_PLUGINS = "de0d2384e90ba19d5bfba9c69b6232552c88d345"


def random_frames(seed: int):
    rng = np.random.default_rng(seed)
    return lambda n: rng.integers(0, 256, (n, S, S, 3), dtype=np.uint8)


class FirstHalf(Weighting):
    """Weight 2 on the first half of every minibatch, 0 on the rest; counts its calls."""

    label = "First half"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.calls = 0

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        self.calls += 1
        return (torch.arange(x.shape[0], device=self.device) < x.shape[0] // 2).float() * 2


class LearnedBias(Weighting):
    """A learned weighting: one logit per minibatch position, pushed up where L̃ is low."""

    learned = True

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.logits = torch.nn.Parameter(torch.zeros(self.config.batch_size))

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return x.shape[0] * torch.softmax(self.logits.detach(), 0)

    def step(self, x: torch.Tensor, log_px: LogPx) -> dict[str, torch.Tensor]:
        losses = -log_px()
        with torch.no_grad():
            self.logits += 1e-3 * (losses - losses.mean()) / losses.std()
        return {"bias_spread": self.logits.detach().std()}

    def modules(self) -> dict[str, torch.nn.Module]:
        return {"bias": torch.nn.ParameterList([self.logits])}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"logits": self.logits.detach().clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        with torch.no_grad():
            self.logits.copy_(state["logits"])


@pytest.fixture
def registered() -> Iterator[None]:
    register_weighting("first_half", FirstHalf)
    register_weighting("learned_bias", LearnedBias)
    yield
    unregister_weighting("first_half")
    unregister_weighting("learned_bias")


def test_the_registry_starts_with_the_papers_methods() -> None:
    assert methods()[:3] == BUILTIN_METHODS == ("rig", "skewfit", "drag")
    assert [weighting_class(m).label for m in BUILTIN_METHODS] == ["RIG", "Skew-Fit", "DRAG"]


def test_a_weighting_registered_from_test_code_trains_a_phase(registered: None) -> None:
    assert methods()[-2:] == ("first_half", "learned_bias")
    rep = Representation(method="first_half", seed=0, **SMALL)
    stats = rep.train_phase(random_frames(0))
    assert isinstance(rep.weighting, FirstHalf) and rep.weighting.calls == 4  # 2 epochs x 2 minibatches
    assert (stats["weight_min"], stats["weight_max"], stats["weight_mean"]) == (0.0, 2.0, 1.0)
    assert stats["ess"] == pytest.approx(10.0)  # half the minibatch of 20
    np.testing.assert_array_equal(rep.sample_weights(random_frames(1)(6)), [2, 2, 2, 0, 0, 0])


def test_a_learned_weighting_steps_saves_and_reports_its_statistics(registered: None, tmp_path: Path) -> None:
    rep = Representation(method="learned_bias", seed=0, **SMALL)
    stats = rep.train_phase(random_frames(0))
    assert stats["bias_spread"] > 0 and stats["weight_max"] > stats["weight_min"]
    rep.save(tmp_path / "rep.pt")
    loaded = Representation.load(tmp_path / "rep.pt")
    torch.testing.assert_close(loaded.weighting.logits, rep.weighting.logits, rtol=0, atol=0)
    a, b = loaded.train_phase(random_frames(2)), rep.train_phase(random_frames(2))
    assert a.pop("phase_time") > 0 and b.pop("phase_time") > 0
    assert a == b  # the same next phase, bit for bit
    with torch.no_grad():
        rep.weighting.logits[0] = float("nan")
    assert rep.nonfinite_parameters() == ["bias.0"]


@dataclass(frozen=True)
class TemperedSettings:
    """The one tunable of the fifth method below."""

    temperature: float = 1.0


class Tempered(Weighting):
    """A fifth weighting, written in test code: n·softmax(−L̃ / temperature), one tunable."""

    Settings = TemperedSettings

    def weights(self, x: torch.Tensor, log_px: LogPx) -> torch.Tensor:
        return x.shape[0] * torch.softmax(-log_px() / self.settings.temperature, dim=0)


def test_a_fifth_method_with_a_tunable_is_one_class_and_one_registry_line(tmp_path: Path) -> None:
    register_weighting("tempered", Tempered)  # the registry line
    try:
        yml = tmp_path / "mine.yml"
        yml.write_text(
            (REPO / "zoo_configs" / "td3.yml").read_text()
            + "\nmine:\n  <<: *default\n  representation:\n    settings: {temperature: 1.0e+9}\n"
        )
        config = load_experiment_config(yml, "mine", "td3", "tempered", {"representation.settings.temperature": 4.0})
        assert config.representation.method == "tempered" and config.representation.settings == {"temperature": 4.0}
        rep = Representation(config=config.representation.replace(**SMALL), seed=0)
        assert rep.weighting.settings == TemperedSettings(temperature=4.0)
        uniform = load_experiment_config(yml, "mine", "td3", "tempered").representation.replace(**SMALL)
        ess = {
            t: Representation(config=c, seed=0).train_phase(random_frames(0))["ess"]
            for t, c in [(4.0, rep.config), (1e9, uniform)]
        }
        assert ess[1e9] > 19.99 and ess[4.0] < 19  # the yml's knob reached the weights (n = 20)
        with pytest.raises(UsageError, match="temprature"):
            load_experiment_config(yml, "mine", "td3", "tempered", {"representation.settings.temprature": 4.0})
        with pytest.raises(UsageError, match="temperature"):
            load_experiment_config(yml, "mine", "td3", "tempered", {"representation.settings.temperature": "hot"})
    finally:
        unregister_weighting("tempered")


def test_registered_methods_are_valid_settings_and_labels(registered: None) -> None:
    from sb3_drag.zoo import plots

    assert RepresentationConfig(method="first_half").method == "first_half"
    assert plots.method_label("first_half") == "First half" and plots.method_label("learned_bias") == "learned_bias"
    assert plots.ordered_methods(["zz", "first_half", "drag", "rig"]) == ["rig", "drag", "first_half", "zz"]


def test_registry_rejects_bad_registrations(registered: None) -> None:
    with pytest.raises(ValueError, match="'drag' is already registered"):
        register_weighting("drag", FirstHalf)
    with pytest.raises(TypeError, match="needs a Weighting subclass"):
        register_weighting("mine", object)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="paper's methods"):
        unregister_weighting("rig")
    with pytest.raises(ValueError, match="did you mean 'first_half'"):
        RepresentationConfig(method="first_hafl")


def test_a_weighting_must_define_its_weights() -> None:
    register_weighting("nothing", Weighting)
    try:
        with pytest.raises(NotImplementedError, match="must define weights"):
            Representation(method="nothing", seed=0, **SMALL).train_phase(random_frames(0))
    finally:
        unregister_weighting("nothing")


def code_before_the_plugins(folder: Path, *paths: str) -> Path:
    """``paths`` of the repository at :data:`BEFORE_PLUGINS`, extracted into ``folder`` (skips without git history)."""
    if shutil.which("git") is None or subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", BEFORE_PLUGINS]).returncode:
        pytest.skip(f"needs git and commit {BEFORE_PLUGINS[:7]} (a clone with history)")
    folder.mkdir()
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", BEFORE_PLUGINS, *paths], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


@pytest.mark.slow
def test_phases_are_bit_identical_to_the_code_before_the_plugins(tmp_path: Path) -> None:
    """Two seeded phases of each paper method, every weight, output and statistic, against the
    last commit before the weighting plug-ins (``tests/phase_digest.py`` under both)."""
    old = code_before_the_plugins(tmp_path / "old", "sb3_drag")
    digests = {}
    for name, root in (("before", old), ("now", REPO)):
        out = tmp_path / f"{name}.npz"
        env = {**os.environ, "PYTHONPATH": str(root)}
        subprocess.run([sys.executable, str(REPO / "tests" / "phase_digest.py"), str(out)], check=True, env=env, cwd=tmp_path)
        digests[name] = dict(np.load(out))
    before, now = digests["before"], digests["now"]
    assert sorted(before) == sorted(now) and len(now) > 300
    assert any(k.startswith("drag/weighter/") for k in now) and now["skewfit/sample_weights"].std() > 0
    differ = [k for k in before if not np.array_equal(before[k], now[k])]
    assert differ == [], differ


@pytest.mark.slow
@pytest.mark.parametrize("method", BUILTIN_METHODS)
def test_a_seeded_train_run_is_bit_identical_to_the_code_before_the_plugins(tmp_path: Path, method: str) -> None:
    """train.py's tiny run (4 phases, 2 evaluations): the same evaluations.npz and representation.pt tensors."""
    import yaml
    from latent_agent import TINY_RUN

    old = code_before_the_plugins(tmp_path / "old", "sb3_drag", "train.py", "zoo_configs")
    (tmp_path / "tiny.yml").write_text(yaml.safe_dump(TINY_RUN))
    folders = {}
    for name, root in (("before", old), ("now", REPO)):
        command = [sys.executable, str(root / "train.py"), "--num-threads", "1", "--device", "cpu", "-conf", "tiny.yml",
                   "--method", method, "--seed", "3", "-n", "700", "-f", f"logs_{name}", "--verbose", "0"]  # fmt: skip
        subprocess.run(command, check=True, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True)
        (folders[name],) = (tmp_path / f"logs_{name}" / "td3").iterdir()
    before, now = (dict(np.load(folders[k] / "evaluations.npz")) for k in ("before", "now"))
    # the run's env, method and seed were added to evaluations.npz since (issue 47); every other array is the same
    assert sorted(now) == sorted([*before, "env", "method", "seed"]) and len(now["timesteps"]) == 2
    assert all(np.array_equal(before[k], now[k]) for k in before), [k for k in before if not np.array_equal(before[k], now[k])]
    tensors = {}
    for name, folder in folders.items():
        state = torch.load(folder / "representation.pt", weights_only=True)
        weighter = state.get("weighting") or {"weighter": state.get("weighter") or {}}  # format 3 / format 2
        assert state["n_phases"] == 4  # at steps 100, 300, 500, 700
        tensors[name] = {**{f"vae.{k}": v for k, v in state["vae"].items()}, **{f"ema.{k}": v for k, v in state["ema_encoder"].items()},
                         **{f"weighter.{k}": v for k, v in weighter["weighter"].items()}}  # fmt: skip
    assert sorted(tensors["before"]) == sorted(tensors["now"]) and ("weighter.head.weight" in tensors["now"]) == (
        method == "drag"
    )
    assert all(torch.equal(tensors["before"][k], tensors["now"][k]) for k in tensors["now"])
