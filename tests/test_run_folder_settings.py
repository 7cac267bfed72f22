"""A run folder you can share (issue 48): no setting silently overridden, nothing non-finite
written, and each case that was a traceback or a hang one line with nothing half-written.

Each test reproduces one case of the issue (S1-S16, T1-T9) on a tiny run (``test_train_cli.TINY``).
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_run_folder import BASE, STEP_200, STEP_400, copy_run, one_error_line, reseal, run_dir, snapshot, write_tiny_run
from test_train_cli import ENV_NAME, write_tiny_conf
from test_untrusted_files import restored_training

from sb3_drag.zoo.cli import main
from sb3_drag.zoo.cli.checkpoint import check_finite, read_checkpoint
from sb3_drag.finite import NonFiniteError
from sb3_drag.zoo.results import EVALUATIONS_FILE, REPLAY_BUFFER_FILE, read_yaml

train_main = importlib.import_module("sb3_drag.zoo.cli.main")  # the module (sb3_drag.zoo.cli.main is also the function)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``test_run_folder``'s finished tiny run (checkpoints at 200 and 400)."""
    return write_tiny_run(tmp_path_factory.mktemp("tiny"))


def _laughs(folder: Path) -> str:
    """A "billion laughs" yml: nine levels of ten aliases each, 10^9 values once expanded."""
    lines = ["default:", "  n_timesteps: 100", "  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"  a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]
    path = folder / "laughs.yml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


BAD_SETTINGS = [
    ("S1_learning_rate_0_in_float32", ["-params", "learning_rate:1e-50"], "learning_rate must be > 0 and representable in float32 (1.4e-45"),
    ("S1_vae_lr_0_in_float32", ["-params", "representation.vae_lr:1e-50"], "vae_lr must be > 0 and representable in float32"),
    ("S1_weighter_lr_0_in_float32", ["-params", "representation.weighter_lr:1e-50"], "weighter_lr must be > 0"),
    ("S2_method_against_flag", ["--method", "drag", "-params", "representation.method:rig"],
     "representation.method:rig conflicts with --method drag: the method comes from --method"),
    ("T1_batch_beyond_memory", ["-params", "batch_size:1e10"], "for batch_size 10000000000 x 104 B per sampled transition; lower it"),
    ("T2_negative_her_goals", ["-params", "replay_buffer_kwargs.n_sampled_goal:-1"], "n_sampled_goal must be an integer >= 0"),
    ("T3_unknown_her_strategy", ["-params", "replay_buffer_kwargs.goal_selection_strategy:futur"],
     "goal_selection_strategy must be one of future, final, episode, got 'futur'; did you mean 'future'"),
    ("T4_billion_laughs", ["-conf", "LAUGHS"], "holds more than 100000 values or nests deeper than 32"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "message"), [c[1:] for c in BAD_SETTINGS], ids=[c[0] for c in BAD_SETTINGS])
def test_a_bad_setting_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = ["-conf", str(write_tiny_conf(tmp_path))]
    argv = [_laughs(tmp_path) if a == "LAUGHS" else a for a in argv]
    assert main([*BASE, *conf, "-n", "100", *argv]) == 2
    one_error_line(capsys.readouterr().err, message)
    assert not (tmp_path / "logs").exists()


def test_repeated_params_merge_in_order_with_a_note_for_a_key_given_twice(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """S16: the second ``-params`` adds to the first; the later value of a repeated key wins, said in one line."""
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    argv = ["-params", "learning_starts:60", "representation_schedule.every:50", "-params", "learning_starts:70"]
    assert main([*BASE, "-conf", str(conf), "-n", "100", "--eval-freq", "-1", *argv]) == 0
    assert capsys.readouterr().err == "train.py: note: -params learning_starts is given 2 times; the last value, 70, is used\n"
    folder = run_dir(tmp_path) / ENV_NAME
    config, args = read_yaml(folder / "config.yml"), read_yaml(folder / "args.yml")
    assert (config["learning_starts"], config["representation_schedule"]["every"]) == (70, 50)
    assert args["hyperparams"] == {"learning_starts": 70, "representation_schedule.every": 50}


def test_config_yml_records_the_algorithms_defaults(tiny_run: Path) -> None:
    """SB3's defaults of the settings the yml leaves out are written too (TINY sets none of these)."""
    config = read_yaml(tiny_run / ENV_NAME / "config.yml")
    assert (config["learning_rate"], config["gamma"], config["tau"], config["policy_delay"]) == (1e-3, 0.99, 0.005, 2)


def test_a_representation_whose_optimiser_state_overflows_stops_in_one_line_keeping_the_last_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """S11-S14: β = 1e30 drives Adam's exp_avg_sq to inf while the parameters stay finite."""
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    argv = ["-n", "400", "--seed", "1", "--save-freq", "50", "--eval-freq", "-1", "-params", "representation.beta:1e30"]
    assert main([*BASE, "-conf", str(conf), *argv]) == 1
    one_error_line(capsys.readouterr().err, "the run diverged: representation phase 1", "optimiser state", "beta=1e+30")
    run = run_dir(tmp_path)
    checkpoint = read_checkpoint(run / "checkpoints")  # the last sound state, usable by a resume
    assert checkpoint.meta["step"] == 52 and not (run / "representation.pt").exists()  # the rollout start after 50


def test_no_checkpoint_or_final_file_is_written_with_a_non_finite_optimiser_state(tiny_run: Path, tmp_path: Path) -> None:
    """Writing and resuming check the same entries: here the VAE's Adam state, the parameters finite."""
    run = copy_run(tiny_run, tmp_path)
    training = restored_training(run, run / "checkpoints" / STEP_400)
    next(iter(training.representation.vae_optimizer.state.values()))["exp_avg_sq"].fill_(float("inf"))
    assert training.representation.nonfinite_parameters() == ["vae_optimizer.state.0.exp_avg_sq"]
    assert training.model.policy is not None and not any(
        torch.isinf(p).any() for p in training.representation.vae.parameters()
    )
    with pytest.raises(NonFiniteError, match=r"it would hold NaN/inf \(representation.vae_optimizer.state.0.exp_avg_sq\)"):
        check_finite(training, "the checkpoint at step 400", tmp_path)


def _edit_args(**changes: object):
    def edit(run: Path) -> None:
        path = run / ENV_NAME / "args.yml"
        path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()), **changes}))

    return edit


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_edit_args(verbose="abc"), "verbose must be an integer, got 'abc'"),
        (_edit_args(num_threads="lots"), "num_threads must be an integer, got 'lots'"),
        (_edit_args(save_freq="abc"), "save_freq must be an integer, got 'abc'"),
        (_edit_args(env_kwargs=5), "env_kwargs must be a mapping, got 5"),
        (_edit_args(n_envs=2), "says n_envs 2, but the run's config.yml has n_envs 1; restore the run's args.yml"),
        (_edit_args(gym_packages=["antigravity"]), "names --gym-packages antigravity, and importing a module runs its code"),
    ],
    ids=["T5_verbose", "T6_num_threads", "T7_save_freq", "S9_env_kwargs", "S8_n_envs", "gym_packages_to_import"],
)
def test_an_edited_args_yml_is_refused_in_one_line_before_anything_is_rewritten(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], edit, message: str
) -> None:
    run = copy_run(tiny_run, tmp_path)
    edit(run)
    before = snapshot(run)
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 2
    one_error_line(capsys.readouterr().err, "args.yml'", message)
    assert snapshot(run) == before


def test_a_truncated_replay_buffer_with_a_recomputed_manifest_falls_back_to_the_checkpoint_before(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """T8"""
    run = copy_run(tiny_run, tmp_path)
    path = run / "checkpoints" / STEP_400 / REPLAY_BUFFER_FILE
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    reseal(path.parent)
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "its contents are unreadable" in err and f"resuming from {STEP_200}" in err, err


def test_a_lock_file_deleted_while_the_run_writes_stops_it_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """T9: once its lock file is gone, a second ``--resume`` could lock a new one and write too."""
    write, calls = train_main.write_checkpoint, [0]

    def write_then_delete_the_lock(checkpoints_dir: Path, *args: object) -> Path:
        calls[0] += 1
        folder = write(checkpoints_dir, *args)  # type: ignore[arg-type]
        (checkpoints_dir.parent / ENV_NAME / "train.lock").unlink()
        return folder

    monkeypatch.setattr(train_main, "write_checkpoint", write_then_delete_the_lock)
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    assert main([*BASE, "-conf", str(conf), "-n", "400", "--save-freq", "200", "--eval-freq", "-1"]) == 1
    one_error_line(
        capsys.readouterr().err, "train.lock' was deleted or replaced while this run wrote", "stopping without writing"
    )
    assert calls == [1] and read_checkpoint(run_dir(tmp_path) / "checkpoints").meta["step"] == 200


def test_a_garbled_evaluations_npz_is_rewritten_from_the_checkpoint_on_resume(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """S10"""
    run = copy_run(tiny_run, tmp_path)
    path = run / EVALUATIONS_FILE
    path.write_bytes(b"\xff" * path.stat().st_size)
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "500"]) == 0
    err = capsys.readouterr().err
    assert err == f"train.py: warning: {str(path)!r} is unreadable; rewritten from {STEP_400}'s copy\n", err
    with np.load(path) as evaluations:
        assert list(evaluations["timesteps"])[:1] == [300]  # the checkpoint's, then the final evaluation's
