"""A run folder that defends itself (issue 31): a final save as safe as a checkpoint, one writer
at a time, checkpoints that belong to their run, logs that survive a resume, untrusted files.

Each test reproduces one case measured on a tiny run (``test_train_cli.TINY``).
"""

from __future__ import annotations

import errno
import io
import os
import re
import zipfile
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.logger import CSVOutputFormat
from stable_baselines3.common.monitor import ResultsWriter, load_results
from stable_baselines3.common.save_util import load_from_zip_file
from test_train_cli import ENV_NAME, TRAIN, _assert_same_runs, saved_buffer, write_tiny_conf

import sb3_drag.zoo.cli.checkpoint as checkpoint_files
from sb3_drag.checks import UsageError
from sb3_drag.zoo.cli import main
from sb3_drag.zoo.cli.checkpoint import FILES, MANIFEST, _sha256, read_checkpoint
from sb3_drag.zoo.cli.logs import ProgressCSVOutputFormat
from sb3_drag.zoo.results import (
    EVALUATIONS_FILE,
    REPLAY_BUFFER_FILE,
    REPRESENTATION_FILE,
    RunFolderLock,
    RunPaths,
    _flock_holder,
)

BASE = ["--num-threads", "1", "--device", "cpu", "--verbose", "0"]
MONITOR = "0.monitor.csv"


def run_dir(tmp_path: Path) -> Path:
    return tmp_path / "logs" / "td3" / f"{ENV_NAME}_1"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tiny run (seed 1, 400 steps) with checkpoints at 200 and 400."""
    return write_tiny_run(tmp_path_factory.mktemp("tiny"))


def write_tiny_run(cwd: Path) -> Path:
    """Run ``tiny_run``'s command in ``cwd``; returns the run folder."""
    conf = write_tiny_conf(cwd)
    result = subprocess.run(
        [sys.executable, str(TRAIN), *BASE, "-conf", str(conf), "--seed", "1", "-n", "400", "--save-freq", "200", "--save-replay-buffer"],
        cwd=cwd, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return run_dir(cwd)


def copy_run(run: Path, tmp_path: Path, name: str = "copy") -> Path:
    copy = tmp_path / name / "td3" / run.name
    shutil.copytree(run, copy)
    return copy


def damaged_copy(run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, damage: Callable[[Path], None]) -> Path:
    """A copy of ``run`` with ``damage`` done to it, to be resumed from ``tmp_path``."""
    copy = copy_run(run, tmp_path)
    damage(copy)
    monkeypatch.chdir(tmp_path)
    return copy


def snapshot(folder: Path) -> dict[Path, tuple[int, int]]:
    return {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in folder.rglob("*")}


def one_error_line(err: str, *parts: str) -> None:
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err, err
    for part in parts:
        assert part in err, err


# --- 1. the final save is a checkpoint -----------------------------------------------------------

#: learning rate 1e6 and 4 gradient steps in the very last rollout only (TINY: train_freq 4)
DIVERGES_AT_THE_END = ["-n", "400", "--seed", "1", "--eval-freq", "-1", "-params", "learning_rate:1e6", "learning_starts:396",
                       "gradient_steps:4", "representation_schedule.every:100000"]  # fmt: skip


@pytest.mark.parametrize("save_freq", [[], ["--save-freq", "200"]], ids=["no_checkpoints", "with_checkpoints"])
def test_a_run_that_diverges_in_its_last_updates_writes_no_final_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], save_freq: list[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    assert main([*BASE, "-conf", str(conf), *DIVERGES_AT_THE_END, *save_freq]) == 1
    one_error_line(capsys.readouterr().err, "the run diverged", "before step 400")
    run = run_dir(tmp_path)
    assert not (run / f"{ENV_NAME}.zip").exists()
    if save_freq:
        assert read_checkpoint(run / "checkpoints").meta["step"] == 200  # the last sound state is kept


def _full_disk(*args: object, **kwargs: object) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _torch_full_disk(*args: object, **kwargs: object) -> None:
    raise RuntimeError("[enforce fail at inline_container.cc:626] . unexpected pos 128 vs 64")  # torch.save's words


@pytest.mark.parametrize(
    ("target", "fail", "flags", "names"),
    [
        (checkpoint_files, ("save_replay_buffer", _full_disk), ["--save-replay-buffer"], "replay_buffer.npz in"),  # the final save
        (TD3, ("save", _full_disk), [], f"{ENV_NAME}.zip in"),
        (torch, ("save", _torch_full_disk), [], "representation.pt after phase 1 in"),  # the first phase's save
    ],
    ids=["final_replay_buffer", "final_model", "phase_representation"],
)  # fmt: skip
def test_a_full_disk_outside_the_checkpoints_is_one_line(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    target: object,
    fail: tuple,
    flags: list[str],
    names: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    monkeypatch.setattr(target, *fail)
    assert main([*BASE, "-conf", str(conf), "--seed", "1", "-n", "200", "--eval-freq", "-1", *flags]) == 1
    one_error_line(capsys.readouterr().err, "cannot write", names, "free disk space, then resume")
    assert not list(run_dir(tmp_path).glob(".tmp_*"))


def _full_disk_from_step_400(write):
    def write_or_fail(self: CSVOutputFormat, key_values: dict, key_excluded: dict, step: int = 0) -> None:
        if key_values.get("time/total_timesteps", 0) >= 400:
            _full_disk()
        write(self, key_values, key_excluded, step)

    return write_or_fail


def _full_disk_from_episode_5(write_row):
    calls = [0]

    def write_row_or_fail(self: ResultsWriter, epinfo: dict) -> None:
        calls[0] += 1
        if calls[0] >= 5:  # the episode ending at step 250
            _full_disk()
        write_row(self, epinfo)

    return write_row_or_fail


@pytest.mark.parametrize(
    ("target", "name", "fail", "file"),
    [
        (CSVOutputFormat, "write", _full_disk_from_step_400, "progress.csv"),  # the row at 400 comes before its checkpoint
        (ResultsWriter, "write_row", _full_disk_from_episode_5, MONITOR),
    ],
    ids=["progress_csv", "monitor"],
)
def test_a_full_disk_in_the_logs_is_one_line_and_the_last_checkpoint_resumes(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    target,
    name: str,
    fail,
    file: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = write_tiny_conf(tmp_path)
    monkeypatch.setattr(target, name, fail(getattr(target, name)))
    assert main([*BASE, "-conf", str(conf), "--seed", "1", "-n", "600", "--save-freq", "200"]) == 1
    one_error_line(capsys.readouterr().err, "cannot write a row of '", f"{file}' (No space left on device)",
                   "the last checkpoint is kept: free disk space, then resume")  # fmt: skip
    monkeypatch.undo()
    run = run_dir(tmp_path)
    assert read_checkpoint(run / "checkpoints").meta["step"] == 200
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    assert len(load_results(str(run))) == 600 // 50 and len(progress_table(run)) == 5


# --- 6. one writer per run folder ----------------------------------------------------------------


def test_a_resume_of_a_folder_in_use_is_refused_in_one_line_and_changes_nothing(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = copy_run(tiny_run, tmp_path)
    monkeypatch.chdir(tmp_path)
    holder = RunFolderLock(RunPaths.of_existing(run))
    holder.acquire()  # as a running train.py holds it (another open file: flock refuses this process too)
    before = snapshot(run)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 2
    one_error_line(capsys.readouterr().err, f"is in use by process {os.getpid()}", "wait for it to end")
    assert snapshot(run) == before
    holder.release()
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0


@pytest.mark.slow
def test_two_resumes_of_one_folder_one_runs_and_one_is_refused(tiny_run: Path, tmp_path: Path) -> None:
    single, double = copy_run(tiny_run, tmp_path, "single"), copy_run(tiny_run, tmp_path, "double")
    resume = [sys.executable, str(TRAIN), *BASE, "-n", "800", "--resume"]
    alone = subprocess.run([*resume, str(single)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert alone.returncode == 0, alone.stderr
    first = subprocess.Popen([*resume, str(double)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock_file = RunPaths.of_existing(double).lock_file
    deadline = time.monotonic() + 600  # start-up alone took 130 s at a load of 12 on 2 cores
    while _flock_holder(lock_file.stat()) != first.pid:  # the first process has taken the folder
        assert first.poll() is None and time.monotonic() < deadline, first.communicate()
        time.sleep(0.05)
    first.send_signal(signal.SIGSTOP)  # holds the folder while the second starts, however slow this machine is
    try:
        second = subprocess.run([*resume, str(double)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2 and second.stdout == "", second.stderr
    one_error_line(second.stderr, f"is in use by process {first.pid}")
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    _assert_same_runs(single, double, 800)
    for name in ("progress.csv", "0.monitor.csv", f"{ENV_NAME}/config.yml", f"{ENV_NAME}/args.yml"):
        assert _without_times(single / name) == _without_times(double / name), name
    assert len((double / ENV_NAME / "command.txt").read_text().splitlines()) == 2  # the refused one added nothing


#: the columns of progress.csv that differ between two runs of the same steps
WALL_CLOCK = ("time/time_elapsed", "time/fps", "representation/phase_time", "eval/time")


def _without_times(path: Path) -> list[list[str]]:
    """A csv or yml file's lines, without the wall-clock columns that differ between two runs; a
    csv's columns in sorted order (SB3 adds new keys in set order, which differs between processes)."""
    lines = path.read_text().splitlines()
    if path.suffix != ".csv":
        return [[line] for line in lines if not line.startswith("resume:")]
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    names = lines[header].split(",")
    keep = sorted((n, i) for i, n in enumerate(names) if n not in ("t", *WALL_CLOCK))
    return [[row.split(",")[i] if i < len(row.split(",")) else "" for _, i in keep] for row in lines[header:]]


# --- kills at chosen moments --------------------------------------------------------------------

KILL_AT = Path(__file__).with_name("kill_at.py")
#: (step of the checkpoint the process starts from, event of tests/kill_at.py, k): the kills in
#: order, each at the k-th event of its process. TINY with --save-freq 100 and -n 1200: phases at
#: 100, 300, ..., evaluations at 300, 600, ..., a row of progress.csv every 200 steps and per evaluation.
KILLS = [
    (0, "step", 150),  # a new run, past its first checkpoint
    (100, "setup", 1),  # setting up the resume
    (100, "reopen", 1),  # the monitor rewritten, progress.csv not yet
    (100, "phase", 2),  # within the phase at 300
    (200, "refresh", 1),  # the buffer's refresh after it
    (200, "evaluation", 1),  # the evaluation at 300
    (200, "evaluation_save", 1),  # evaluated, evaluations.npz not yet written
    (200, "checkpoint", 1),  # the checkpoint at 300 written, not renamed
    (200, "checkpoint_yaml", 3),  # the checkpoint at 300 renamed, latest.yml not updated
    (300, "row", 2),  # after the second row of progress.csv (600)
    (500, "episode", 3),  # after the monitor's row of the episode ending at 650
    (600, "representation_save", 1),  # representation.pt after the phase at 700
    (600, "phase", 1),  # within the phase at 700
    (600, "step", 260),  # between checkpoints, two checkpoints on
    (800, "checkpoint_yaml", 2),  # the checkpoint at 900: its temporary folder without its manifest
    (800, "evaluation", 1),  # the evaluation at 900
    (800, "refresh", 2),  # the refresh after the phase at 1100
    (1000, "checkpoint", 2),  # the checkpoint at the end (1200), not renamed
    (1100, "final", 1),  # the checkpoint at 1200 written, the final files not
    (1200, "final_file", 2),  # a resume that only writes the final files: the model written, the replay buffer not
]


@pytest.mark.slow
def test_sigkill_at_twenty_chosen_moments_gives_the_uninterrupted_run_bit_for_bit(tmp_path: Path) -> None:
    """Kill a tiny run at 20 moments chosen by events (so the same on any machine), resume after
    each: the finished run equals one never killed, bit for bit, logs included."""
    common = [*BASE, "-conf", str(write_tiny_conf(tmp_path)), "--seed", "7", "--save-replay-buffer", "--save-freq", "100"]
    straight = subprocess.run([sys.executable, str(TRAIN), *common, "-f", "straight", "-n", "1200"],
                              cwd=tmp_path, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert straight.returncode == 0, straight.stderr
    run = tmp_path / "killed" / "td3" / f"{ENV_NAME}_1"
    starts = []
    for i, (_, event, k) in enumerate(KILLS):
        argv = [*common, "-f", "killed", "-n", "1200"] if i == 0 else [*BASE, "--resume", str(run), "-n", "1200"]
        starts.append(read_checkpoint(run / "checkpoints").meta["step"] if i else 0)
        killed = subprocess.run([sys.executable, str(KILL_AT), event, str(k), *argv],
                                cwd=tmp_path, capture_output=True, text=True, timeout=600)  # fmt: skip
        assert killed.returncode == -signal.SIGKILL, f"kill {i} ({event} {k}) from step {starts[-1]}: {killed.stderr}"
    resumed = subprocess.run([sys.executable, str(TRAIN), *BASE, "--resume", str(run), "-n", "1200"],
                             cwd=tmp_path, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert resumed.returncode == 0 and "Traceback" not in resumed.stderr, resumed.stderr
    assert starts == [start for start, _, _ in KILLS]  # the same moments on any machine
    assert_bit_identical(tmp_path / "straight" / "td3" / f"{ENV_NAME}_1", run)


# --- 2, 3. checkpoints belong to their run, and a checkpoint that cannot be used falls back ------

STEP_200, STEP_400 = "step_0000000200", "step_0000000400"


def reseal(folder: Path) -> None:
    """Rewrite a checkpoint's manifest for its current files, as if it had been written so."""
    files = {name: {"size": (folder / name).stat().st_size, "sha256": _sha256(folder / name)} for name in FILES}
    (folder / MANIFEST).write_text(yaml.safe_dump({"format_version": 1, "files": files}))


def another_runs_checkpoint(folder: Path) -> None:
    """The checkpoint of a run with the same config and seed 12 (what its meta.yml says)."""
    meta = yaml.safe_load((folder / "meta.yml").read_text())
    (folder / "meta.yml").write_text(yaml.safe_dump({**meta, "seed": 12}))


def renamed_to_step_300(folder: Path) -> None:
    shutil.copytree(folder.parent / STEP_200, folder.parent / "step_0000000300")
    shutil.rmtree(folder)


def nan_in_the_representation(folder: Path) -> None:
    state = torch.load(folder / "state.pt", weights_only=False)
    next(iter(state["representation"]["vae"].values())).fill_(float("nan"))
    torch.save(state, folder / "state.pt")


def nan_in_the_policy(folder: Path) -> None:
    with zipfile.ZipFile(folder / "model.zip") as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    policy = torch.load(io.BytesIO(entries["policy.pth"]), weights_only=True)
    next(iter(policy.values())).fill_(float("nan"))
    buffer = io.BytesIO()
    torch.save(policy, buffer)
    entries["policy.pth"] = buffer.getvalue()
    with zipfile.ZipFile(folder / "model.zip", "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (another_runs_checkpoint, "another run's checkpoint (seed 12, this run's 1)"),
        (renamed_to_step_300, "step_0000000300: its step is 200 (state.pt: 200), its folder's is 300"),
        (nan_in_the_representation, "it holds NaN/inf (representation.vae."),
        (nan_in_the_policy, "it holds NaN/inf (policy."),
    ],
    ids=["seed_12", "renamed_folder", "nan_representation", "nan_policy"],
)  # fmt: skip
def test_a_checkpoint_of_another_run_or_that_cannot_be_used_falls_back(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], edit, reason: str
) -> None:
    run = copy_run(tiny_run, tmp_path)
    newest = run / "checkpoints" / STEP_400
    edit(newest)
    for folder in (run / "checkpoints").glob("step_*"):
        reseal(folder)  # every file matches its manifest: only what it holds is wrong
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: warning: ") and reason in err, err
    assert "resuming from step_0000000200" in err
    assert read_checkpoint(run / "checkpoints").meta["step"] == 600


# --- 4, 5. logs that survive; every run file is untrusted input ----------------------------------


def _cut_progress(run: Path) -> None:
    path = run / "progress.csv"
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:3]))


def _delete_progress(run: Path) -> None:
    (run / "progress.csv").unlink()


def _garble(name: str):
    def garble(run: Path) -> None:
        path = run / name
        data = path.read_bytes()
        path.write_bytes(data[:20] + b"\xff\xfe\xc3" + data[23:])  # same size, no longer UTF-8

    return garble


def _another_runs_args(run: Path) -> None:
    """The args.yml of a run of the same config with seed 12."""
    path = run / ENV_NAME / "args.yml"
    path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()), "seed": 12}))


def _cut_monitor(run: Path) -> None:
    path = run / MONITOR
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:4]))


def _delete_monitor(run: Path) -> None:
    (run / MONITOR).unlink()


def _same_size_edit(old: bytes, new: bytes, name: str = MONITOR):
    def edit(run: Path) -> None:
        path = run / name
        data = path.read_bytes()
        assert len(old) == len(new) and old in data
        path.write_bytes(data.replace(old, new, 1))

    return edit


def _drop_a_row(run: Path) -> None:
    path = run / MONITOR
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:3] + lines[4:]))


def _without_the_monitor_copy(run: Path) -> None:
    """The run's checkpoints as written before they kept a copy of the monitor."""
    for folder in (run / "checkpoints").glob("step_*"):
        state = torch.load(folder / "state.pt", weights_only=False)
        del state["monitor"]["content"]
        torch.save(state, folder / "state.pt")
        reseal(folder)


def _without_the_copy(damage):
    def damage_an_older_run(run: Path) -> None:
        _without_the_monitor_copy(run)
        _without_the_progress_copy(run)
        damage(run)

    return damage_an_older_run


def _without_the_progress_copy(run: Path) -> None:
    """The run's checkpoints as written before they kept a copy of progress.csv."""
    for folder in (run / "checkpoints").glob("step_*"):
        state = torch.load(folder / "state.pt", weights_only=False)
        del state["progress"]
        torch.save(state, folder / "state.pt")
        reseal(folder)


def _progress_header_edit(run: Path) -> None:
    """The first column renamed, same size."""
    path = run / "progress.csv"
    data = path.read_bytes()
    path.write_bytes(b"X" + data[1:])


def _progress_value_edit(run: Path) -> None:
    """One digit of the first data row changed, same size."""
    path = run / "progress.csv"
    header, first, rest = path.read_bytes().split(b"\n", 2)
    i = next(i for i, c in enumerate(first) if chr(c).isdigit())
    first = first[:i] + (b"7" if first[i : i + 1] != b"7" else b"8") + first[i + 1 :]
    path.write_bytes(b"\n".join([header, first, rest]))


def _progress_new_column(run: Path) -> None:
    """What SB3 writes after the checkpoint when a new key appears: every row gets one more column."""
    path = run / "progress.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0] + ",later/key", *(line + "," for line in lines[1:])]) + "\n")


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (_without_the_copy(_cut_progress), "progress.csv' holds 2 rows"),  # checkpoints without the copy
        (_without_the_copy(_delete_progress), "progress.csv' holds 0 rows"),
        (_without_the_copy(_garble("progress.csv")), "progress.csv' is not UTF-8 text"),
        (_garble(f"{ENV_NAME}/config.yml"), "config.yml'"),
        (_garble(f"{ENV_NAME}/args.yml"), "args.yml'"),
        (_another_runs_args, "seed 1, this run's 12); step_0000000200: another run's checkpoint (seed 1, this run's 12)): "
                             "the run's args.yml is another run's; restore the run's own args.yml"),
        (_without_the_copy(_cut_monitor), "at the checkpoint: episodes were lost"),  # checkpoints without the copy
        (_without_the_copy(_garble(MONITOR)), "0.monitor.csv' is not UTF-8 text"),
    ],
    ids=["progress_cut", "progress_deleted", "progress_not_utf8", "config_not_utf8", "args_not_utf8", "args_of_another_run",
         "monitor_cut_old_checkpoint", "monitor_not_utf8_old_checkpoint"],
)  # fmt: skip
def test_a_damaged_run_file_is_refused_in_one_line_before_anything_is_rewritten(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], damage, message: str
) -> None:
    run = damaged_copy(tiny_run, tmp_path, monkeypatch, damage)
    before = snapshot(run)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 2
    one_error_line(capsys.readouterr().err, message)
    assert snapshot(run) == before


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        (_cut_monitor, "holds "),  # (the phrase ends "at the checkpoint (rows lost)")
        (_delete_monitor, "is missing"),
        (_garble(MONITOR), "differs from the checkpoint's copy"),  # same size, no longer UTF-8
        (_same_size_edit(b"r,l,t,is_success", b"r,l,x,is_success"), "differs from the checkpoint's copy"),  # columns
        (_same_size_edit(b"\n0.0,50,", b"\n1.0,50,"), "differs from the checkpoint's copy"),  # a value, same size
        (_drop_a_row, "holds "),
    ],
    ids=["cut", "deleted", "not_utf8_same_size", "wrong_columns_same_size", "edited_value_same_size", "row_dropped"],
)  # fmt: skip
def test_a_damaged_monitor_is_rewritten_from_the_checkpoint_with_one_warning(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], damage, why: str
) -> None:
    run = damaged_copy(tiny_run, tmp_path, monkeypatch, damage)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"train.py: warning: {str(run / MONITOR)!r} {why}"), err
    assert err.endswith(f"; rewritten from {STEP_400}'s copy\n"), err
    assert (run / MONITOR).read_bytes().startswith((tiny_run / MONITOR).read_bytes())  # the 400 steps at the checkpoint
    assert len(load_results(str(run))) == 600 // 50


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        (_cut_progress, "holds 2 rows"),
        (_delete_progress, "is missing"),
        (_garble("progress.csv"), "is not UTF-8 text"),
        (_progress_header_edit, "differs from the checkpoint's copy"),  # wrong columns, same size
        (_progress_value_edit, "differs from the checkpoint's copy"),  # a value, same size
    ],
    ids=["cut", "deleted", "not_utf8_same_size", "wrong_columns_same_size", "edited_value_same_size"],
)  # fmt: skip
def test_a_damaged_progress_csv_is_rewritten_from_the_checkpoint_with_one_warning(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], damage, why: str
) -> None:
    run = damaged_copy(tiny_run, tmp_path, monkeypatch, damage)
    kept = torch.load(run / "checkpoints" / STEP_400 / "state.pt", weights_only=False)["progress"]
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    err = capsys.readouterr().err
    progress = run / "progress.csv"
    assert err.count("\n") == 1 and err.startswith(f"train.py: warning: {str(progress)!r} {why}"), err
    assert err.endswith(f"; rewritten from {STEP_400}'s copy\n"), err
    assert progress.read_text().startswith(kept) and len(progress.read_text()) > len(kept)  # the kept rows, then new ones


def test_a_progress_csv_that_gained_a_column_after_the_checkpoint_is_no_damage(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = damaged_copy(tiny_run, tmp_path, monkeypatch, _progress_new_column)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    assert capsys.readouterr().err == ""


def test_a_checkpoint_without_the_monitor_copy_resumes_with_the_file_cut_back_to_it(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = copy_run(tiny_run, tmp_path)
    _without_the_monitor_copy(run)
    with (run / MONITOR).open("a") as f:
        f.write("0.0,50,99.0,False\n")  # an episode after the checkpoint, which the resume replays
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    assert (run / MONITOR).read_bytes().startswith((tiny_run / MONITOR).read_bytes())
    assert len(load_results(str(run))) == 600 // 50


def progress_table(run: Path) -> pd.DataFrame:
    """``progress.csv`` without its wall-clock columns, in sorted column order (SB3 adds new keys in set order)."""
    table = pd.read_csv(run / "progress.csv")
    return table.drop(columns=[c for c in WALL_CLOCK if c in table]).sort_index(axis=1)


def _same(a: object, b: object, name: str) -> None:
    """Nested dicts, lists, tensors and arrays equal bit for bit (NaN equal to NaN)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), name
        for key in a:
            _same(a[key], b[key], f"{name}.{key}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), name
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{name}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), name
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name


def assert_bit_identical(run_a: Path, run_b: Path) -> None:
    """Two finished runs made the same computation: model, replay buffer, representation and
    evaluations bit for bit, the monitor and ``progress.csv`` but for their wall-clock columns."""
    model = f"{ENV_NAME}.zip"
    _same(load_from_zip_file(run_a / model, device="cpu")[1], load_from_zip_file(run_b / model, device="cpu")[1], model)
    if (run_a / REPLAY_BUFFER_FILE).is_file() or (run_b / REPLAY_BUFFER_FILE).is_file():
        buffer_a, buffer_b = saved_buffer(run_a / REPLAY_BUFFER_FILE), saved_buffer(run_b / REPLAY_BUFFER_FILE)
        arrays = [k for k, v in vars(buffer_a).items() if isinstance(v, (np.ndarray, dict))]
        _same({k: getattr(buffer_a, k) for k in arrays}, {k: getattr(buffer_b, k) for k in arrays}, REPLAY_BUFFER_FILE)
    rep = REPRESENTATION_FILE
    _same(torch.load(run_a / rep, weights_only=False), torch.load(run_b / rep, weights_only=False), rep)
    with np.load(run_a / EVALUATIONS_FILE) as ea, np.load(run_b / EVALUATIONS_FILE) as eb:
        _same(dict(ea), dict(eb), EVALUATIONS_FILE)
    monitor_a, monitor_b = (load_results(str(run)).drop(columns=["t"]) for run in (run_a, run_b))
    pd.testing.assert_frame_equal(monitor_a, monitor_b, check_exact=True)
    pd.testing.assert_frame_equal(progress_table(run_a), progress_table(run_b), check_exact=True)


@pytest.mark.parametrize(
    "checkpoint",
    [252, 452],  # between two rows (every 200 steps); 452: frames seen before it were encoded by the refresh at 300
)
def test_a_resumed_run_equals_an_uninterrupted_run_progress_csv_included(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, checkpoint: int
) -> None:
    """The row that spans the checkpoint keeps what was recorded before it (diagnostics means,
    losses, phase stats), and the latent cache is kept, so that no frame is encoded in another batch."""
    monkeypatch.chdir(tmp_path)
    common = [*BASE, "-conf", str(write_tiny_conf(tmp_path)), "--seed", "1", "--save-freq", str(checkpoint - 2)]
    assert main([*common, "--save-replay-buffer", "-f", "straight", "-n", "600"]) == 0
    assert main([*common, "-f", "halves", "-n", str(checkpoint)]) == 0
    straight, halves = (tmp_path / f / "td3" / f"{ENV_NAME}_1" for f in ("straight", "halves"))
    assert main([*BASE, "--save-replay-buffer", "--resume", str(halves), "-n", "600"]) == 0
    pd.testing.assert_frame_equal(progress_table(straight), progress_table(halves), check_exact=True)
    assert_bit_identical(straight, halves)


def test_a_checkpoint_written_before_the_pending_values_were_kept_still_resumes(
    tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = copy_run(tiny_run, tmp_path)
    for folder in (run / "checkpoints").glob("step_*"):
        state = torch.load(folder / "state.pt", weights_only=False)
        del state["logger"]
        torch.save(state, folder / "state.pt")
        reseal(folder)
    monkeypatch.chdir(tmp_path)
    assert main([*BASE, "--resume", str(run), "-n", "600"]) == 0
    assert read_checkpoint(run / "checkpoints").state["logger"]["name_to_value"]


def test_a_kill_while_a_resume_reopens_progress_csv_keeps_its_rows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "progress.csv"
    path.write_text("time/total_timesteps\n0\n1\n2\n")
    opened = CSVOutputFormat.__init__

    def open_then_die(self: CSVOutputFormat, filename: str) -> None:
        opened(self, filename)
        raise KeyboardInterrupt  # as a SIGKILL right after the file was opened

    monkeypatch.setattr(CSVOutputFormat, "__init__", open_then_die)
    with pytest.raises(KeyboardInterrupt):
        ProgressCSVOutputFormat(str(path), keep_rows=2)
    assert path.read_text() == "time/total_timesteps\n0\n1\n2\n" and list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("given", ["logs", "logs/td3"])
def test_resume_of_a_folder_above_the_runs_names_the_runs_below_it(tmp_path: Path, given: str) -> None:
    """``--resume logs/td3`` (the algo folder) says which run folders to give instead."""
    for run in ("sb3_drag-PixelMaze1-v0_1", "sb3_drag-PixelMaze1-v0_2"):
        (tmp_path / "logs" / "td3" / run / "sb3_drag-PixelMaze1-v0").mkdir(parents=True)
        (tmp_path / "logs" / "td3" / run / "sb3_drag-PixelMaze1-v0" / "args.yml").write_text("algo: td3\n")
    runs = ", ".join(str(tmp_path / "logs" / "td3" / f"sb3_drag-PixelMaze1-v0_{i}") for i in (1, 2))
    with pytest.raises(UsageError, match=f"not a train.py run folder .*; the run folders below it: {re.escape(runs)}$"):
        RunPaths.of_existing(tmp_path / given)
