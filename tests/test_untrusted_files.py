"""A run folder is data (issue 48): loading one never runs code, whoever wrote it.

Each test plants a harmless payload (a pickle that creates a marker file when it is unpickled)
where a shared run folder can hold one, with the manifest's checksums recomputed as anyone can,
and loads the folder as a user does: ``--resume``, ``enjoy.py`` (every path), ``-i``. The marker
never appears: the file is refused in one line, or the pickle in it is never read.
"""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from test_run_folder import (
    BASE,
    STEP_200,
    STEP_400,
    assert_bit_identical,
    copy_run,
    one_error_line,
    reseal,
    run_dir,
    write_tiny_run,
)
from test_train_cli import ENV_NAME, write_tiny_conf

from sb3_drag.zoo.cli import main
from sb3_drag.zoo.cli.assembly import Training
from sb3_drag.zoo.cli.checkpoint import MANIFEST, Checkpoint, _sha256, read_checkpoint, restore_training
from sb3_drag.zoo.cli.convert import main as convert_main
from sb3_drag.zoo.cli.enjoy import main as enjoy_main
from sb3_drag.zoo.cli.enjoy import run_paths
from sb3_drag.zoo.config import build_experiment_config, select_section
from sb3_drag.plain import load_state, restore, snapshot
from sb3_drag.zoo.results import REPLAY_BUFFER_FILE, REPRESENTATION_FILE, read_yaml


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``test_run_folder``'s finished tiny run (checkpoints at 200 and 400, a final replay buffer)."""
    return write_tiny_run(tmp_path_factory.mktemp("tiny"))


class Payload:
    """Unpickling it creates ``marker``: it stands for any code a pickle can run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return open, (str(self.marker), "w")


def _checkpoints(run: Path) -> list[Path]:
    return sorted((run / "checkpoints").glob("step_*"))


def _poison_state(folder: Path, marker: Path) -> None:
    torch.save({"format_version": 2, "representation": Payload(marker)}, folder / "state.pt")


def _poison_buffer_with_a_pickle(folder: Path, marker: Path) -> None:
    (folder / REPLAY_BUFFER_FILE).write_bytes(pickle.dumps(Payload(marker)))


def _poison_buffer_array(folder: Path, marker: Path) -> None:
    """The buffer's header as written, one of its arrays an object array holding the payload."""
    with np.load(folder / REPLAY_BUFFER_FILE) as npz:
        arrays = dict(npz)
    arrays["a0"] = np.array([Payload(marker)], dtype=object)
    with (folder / REPLAY_BUFFER_FILE).open("wb") as f:
        np.savez(f, **arrays)


def _poison_model_zip(path: Path, marker: Path, extra_key: bool = False) -> None:
    """Every cloudpickled entry of the model's ``data`` (or one more) replaced by the payload."""
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    payload = {":type:": "<class 'object'>", ":serialized:": base64.b64encode(pickle.dumps(Payload(marker))).decode()}
    keys = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    assert len(keys) >= 10  # classes, spaces, schedules, the last observation, ...
    keys = ["extra_key"] if extra_key else keys
    data.update(dict.fromkeys(keys, payload))
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


@pytest.fixture
def marker(tmp_path: Path) -> Path:
    return tmp_path / "payload_ran"


def _resumed(run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    monkeypatch.chdir(tmp_path)
    return main([*BASE, "--resume", str(run), "-n", "600"])


@pytest.mark.parametrize(
    ("poison", "message"),
    [
        (_poison_state, "state.pt or meta.yml is unreadable (UnpicklingError)"),
        (_poison_buffer_with_a_pickle, "its contents are unreadable (ValueError)"),
    ],
    ids=["state_pt", "replay_buffer_pickle"],
)
def test_a_pickle_in_a_resealed_checkpoint_is_refused_on_resume(
    tiny_run: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    marker: Path,
    poison,
    message: str,
) -> None:
    run = copy_run(tiny_run, tmp_path)
    for folder in _checkpoints(run):
        poison(folder, marker)
        reseal(folder)
    assert _resumed(run, tmp_path, monkeypatch) == 2
    one_error_line(capsys.readouterr().err, "no usable checkpoint", message)
    assert not marker.exists()


def test_an_object_array_in_the_replay_buffer_is_refused_on_resume(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], marker: Path
) -> None:
    run = copy_run(tiny_run, tmp_path)
    _poison_buffer_array(run / "checkpoints" / STEP_400, marker)
    reseal(run / "checkpoints" / STEP_400)
    assert _resumed(run, tmp_path, monkeypatch) == 2
    one_error_line(capsys.readouterr().err, f"{STEP_400}'s {REPLAY_BUFFER_FILE} does not fit", "allow_pickle=False")
    assert not marker.exists()


def test_the_pickles_in_a_checkpoints_model_zip_are_never_read_on_resume(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, marker: Path
) -> None:
    """SB3's ``load`` gets a ``custom_objects`` entry for every cloudpickled key of ``data``."""
    run = copy_run(tiny_run, tmp_path)
    for folder in _checkpoints(run):
        _poison_model_zip(folder / "model.zip", marker)
        reseal(folder)
    assert _resumed(run, tmp_path, monkeypatch) == 0
    assert not marker.exists() and read_checkpoint(run / "checkpoints").meta["step"] == 600


def test_a_pickled_key_train_py_never_writes_is_refused_on_resume(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], marker: Path
) -> None:
    run = copy_run(tiny_run, tmp_path)
    _poison_model_zip(run / "checkpoints" / STEP_400 / "model.zip", marker, extra_key=True)
    reseal(run / "checkpoints" / STEP_400)
    assert _resumed(run, tmp_path, monkeypatch) == 2
    one_error_line(capsys.readouterr().err, "holds a pickled 'extra_key', which train.py never writes")
    assert not marker.exists()


def _enjoy_error(capsys: pytest.CaptureFixture[str], *parts: str) -> None:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("enjoy.py: error: ") and "Traceback" not in err, err
    for part in parts:
        assert part in err, err


@pytest.mark.parametrize("flags", [[], ["--load-best"], ["--load-checkpoint", "400"]], ids=["final", "best", "checkpoint"])
def test_enjoy_never_reads_the_pickles_in_a_model_zip(tiny_run: Path, tmp_path: Path, marker: Path, flags: list[str]) -> None:
    run = copy_run(tiny_run, tmp_path)
    for model in [run / f"{ENV_NAME}.zip", run / "best_model.zip", run / "checkpoints" / STEP_400 / "model.zip"]:
        _poison_model_zip(model, marker)
    reseal(run / "checkpoints" / STEP_400)
    assert enjoy_main([str(run), "-n", "5", *flags]) == 0
    assert not marker.exists()


@pytest.mark.parametrize("resealed", [True, False], ids=["resealed", "manifest_as_written"])
def test_enjoy_refuses_a_pickled_state_pt_of_a_checkpoint_in_one_line(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], marker: Path, resealed: bool
) -> None:
    run = copy_run(tiny_run, tmp_path)
    _poison_state(run / "checkpoints" / STEP_200, marker)
    if resealed:
        reseal(run / "checkpoints" / STEP_200)
    assert enjoy_main([str(run), "-n", "5", "--load-checkpoint", "200"]) == 2
    _enjoy_error(capsys, "holds a pickled object, which is refused" if resealed else "state.pt has ")
    assert not marker.exists()


def test_enjoy_refuses_a_pickled_representation_pt_in_one_line(
    tiny_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], marker: Path
) -> None:
    """T10: a pickle where ``representation.pt`` should be is one line, not a traceback."""
    run = copy_run(tiny_run, tmp_path)
    torch.save({"config": Payload(marker)}, run / REPRESENTATION_FILE)
    assert enjoy_main([str(run), "-n", "5"]) == 2
    _enjoy_error(capsys, "representation.pt' is unreadable: it holds a pickled object, which is refused")
    assert not marker.exists()


def test_a_trained_agent_whose_model_zip_holds_pickles_continues_without_reading_them(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, marker: Path
) -> None:
    """``-i``: the model through ``custom_objects``, its ``replay_buffer.npz`` as arrays."""
    run = copy_run(tiny_run, tmp_path)
    _poison_model_zip(run / f"{ENV_NAME}.zip", marker)
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    assert main([*BASE, "-conf", str(conf), "-i", str(run / f"{ENV_NAME}.zip"), "-n", "200", "--eval-freq", "-1"]) == 0
    assert not marker.exists()


def test_a_trained_agent_beside_an_old_pickled_replay_buffer_is_refused_with_the_conversion_command(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], marker: Path
) -> None:
    run = copy_run(tiny_run, tmp_path)
    (run / REPLAY_BUFFER_FILE).unlink()
    (run / "replay_buffer.pkl").write_bytes(pickle.dumps(Payload(marker)))
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    assert main([*BASE, "-conf", str(conf), "-i", str(run / f"{ENV_NAME}.zip"), "-n", "200"]) == 2
    one_error_line(
        capsys.readouterr().err, "replay_buffer.pkl' is a pickle", "python -m sb3_drag.zoo.cli.convert --trust-pickle"
    )
    assert not marker.exists() and not run_dir(tmp_path).exists()


@pytest.mark.parametrize(
    ("setting", "allowed"),
    [
        ("policy_kwargs.activation_fn:tempfile.mkdtemp", "give a subclass of Module from torch.nn, e.g. 'torch.nn.ReLU'"),
        (
            "policy_kwargs.activation_fn:torch.nn.functional.relu",
            "is not a class of the kind allowed; give a subclass of Module",
        ),
        ("policy:os.system", "give a subclass of BasePolicy from stable_baselines3 or sb3_contrib or sb3_drag"),
        ("replay_buffer_class:shutil.rmtree", "give a subclass of DRAGBuffer from sb3_drag"),
        ("policy_kwargs.optimizer_class:os.system", "give a subclass of Optimizer from torch.optim"),
    ],
    ids=["activation_function", "activation_not_a_class", "policy", "replay_buffer_class", "optimizer_class"],
)
@pytest.mark.parametrize("where", ["params", "yml"])
def test_a_dotted_name_outside_the_allow_list_is_refused_before_it_is_imported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], setting: str, allowed: str, where: str
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    key, value = setting.split(":", 1)
    if where == "yml":
        section = yaml.safe_load(conf.read_text())
        *parents, last = key.split(".")
        target = section["default"]
        for parent in parents:
            target = target.setdefault(parent, {})
        target[last] = value
        conf.write_text(yaml.safe_dump(section))
    params = ["-params", setting] if where == "params" else []
    assert main([*BASE, "-conf", str(conf), "-n", "100", *params]) == 2
    one_error_line(capsys.readouterr().err, f"{key.split('.')[-1]}: {value!r} ", allowed)
    assert not (tmp_path / "logs").exists()


ENV_ID = "sb3_drag/PixelMaze1-v0"


def restored_training(run: Path, folder: Path) -> Training:
    """A tiny run's objects rebuilt from its checkpoint in ``folder``, as ``--resume`` does."""
    paths = run_paths(run)
    config = build_experiment_config(dict(select_section(read_yaml(paths.config_file), ENV_ID, paths.config_file)), "td3")
    checkpoint = Checkpoint(folder, read_yaml(folder / "meta.yml"), load_state(folder / "state.pt"))
    return restore_training(checkpoint, config, "td3", ENV_ID, 1, "cpu", 0)


def _as_written_before_this_change(run: Path) -> None:
    """The run's checkpoints and final buffer as sb3_drag wrote them while it pickled: ``state.pt``
    a pickle with the envs pickled inside, ``replay_buffer.pkl`` SB3's pickle, manifest format 1."""
    for folder in _checkpoints(run):
        training = restored_training(run, folder)
        for path in (folder / "replay_buffer.pkl", run / "replay_buffer.pkl"):
            training.model.save_replay_buffer(path)
        state = load_state(folder / "state.pt")
        state["env"]["envs"] = pickle.dumps(training.latent_env.venv.envs)
        del state["model"]
        state["format_version"] = 1
        torch.save(state, folder / "state.pt")
        (folder / REPLAY_BUFFER_FILE).unlink()
        names = ["model.zip", "replay_buffer.pkl", "state.pt", "meta.yml"]
        files = {name: {"size": (folder / name).stat().st_size, "sha256": _sha256(folder / name)} for name in names}
        (folder / MANIFEST).write_text(yaml.safe_dump({"format_version": 1, "files": files}))
    (run / REPLAY_BUFFER_FILE).unlink()


def test_a_run_folder_written_before_is_refused_with_its_conversion_and_converted_resumes_bit_for_bit(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    old, new = copy_run(tiny_run, tmp_path, "old"), copy_run(tiny_run, tmp_path, "new")
    _as_written_before_this_change(old)
    assert _resumed(old, tmp_path, monkeypatch) == 2
    one_error_line(
        capsys.readouterr().err,
        "replay_buffer.pkl' is a pickle",
        f"python -m sb3_drag.zoo.cli.convert --trust-pickle {str(old)!r}",
    )
    assert convert_main([str(old)]) == 2 and "add --trust-pickle if you trust" in capsys.readouterr().err
    assert convert_main(["--trust-pickle", str(old)]) == 0
    assert capsys.readouterr().out == f"converted {STEP_400}, {STEP_200}, replay_buffer.pkl\n"
    assert not list(old.rglob("*.pkl"))
    assert _resumed(old, tmp_path, monkeypatch) == 0 and _resumed(new, tmp_path, monkeypatch) == 0
    assert_bit_identical(old, new)


def test_an_env_saved_under_rl_zoos_time_limit_restores_under_gymnasiums_and_back() -> None:
    """rl_zoo3 swaps gymnasium's TimeLimit for its subclass when imported: either one resumes the other's episode."""
    from rl_zoo3.gym_patches import PatchedTimeLimit  # importing it patches gymnasium, as in a process that uses rl_zoo3

    def env(wrapper: type) -> gym.Env:
        return wrapper(gym.make("sb3_drag/PixelMaze1-v0", image_size=32).env, max_episode_steps=50)

    for saved_with, resumed_with in [(gym.wrappers.TimeLimit, PatchedTimeLimit), (PatchedTimeLimit, gym.wrappers.TimeLimit)]:
        saved = env(saved_with)
        saved.reset(seed=0)
        for _ in range(7):
            saved.step(saved.action_space.sample())
        resumed = restore(env(resumed_with), snapshot(saved))
        assert type(resumed) is resumed_with and resumed._elapsed_steps == 7
