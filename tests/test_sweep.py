"""sb3_drag.zoo.sweep: sweep files -> trials, one trial on disk (skip, resume), Ray Tune with kills and relaunches."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from sb3_drag.zoo.cli.arguments import parse_args
from sb3_drag.zoo.config import ZOO_CONFIGS
from sb3_drag.zoo.results import latest_checkpoint_step
from sb3_drag.zoo.sweep import TrialError, TrialState, load_sweep, parse_sweep, run_trial, trial_state
from sb3_drag.zoo.sweep.main import main as sweep_main
from sb3_drag.zoo.sweep.ray_tune import require_ray
from sb3_drag.zoo.sweep.spec import Trial, format_value, parse_resources
from sb3_drag.zoo.sweep.trial import DONE_MARKER, find_run_dir, read_record, trial_file
from sb3_drag.zoo.yml import parse_value
from latent_agent import TINY_YML_REPRESENTATION

REPO = Path(__file__).resolve().parents[1]
MAZE1, MAZE2 = "sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze2-v0"
#: a train.py config small enough for seconds per run on one core (32 px, tiny VAE and agent)
TINY_CONFIG = {
    "default": {
        "n_timesteps": 300,
        "n_envs": 1,
        "env_kwargs": {"image_size": 32},
        "representation": dict(TINY_YML_REPRESENTATION),
        "representation_schedule": {"every": 150},
        "learning_starts": 100,
        "batch_size": 32,
        "buffer_size": 2000,
        "train_freq": 8,
        "policy_kwargs": {"net_arch": [16]},
        "evaluation": {"n_goals": 16, "eval_freq": 150, "n_eval_envs": 4},
    }
}


@pytest.fixture()
def tiny_conf(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY_CONFIG))
    return path


def write_sweep(path: Path, **entries: Any) -> Path:
    path.write_text(yaml.safe_dump(entries, sort_keys=False))
    return path


# --- optional dependency ---------------------------------------------------------------------


def test_import_sb3_drag_and_sweep_does_not_import_ray() -> None:
    code = "import sys, sb3_drag, sb3_drag.zoo.sweep, sb3_drag.zoo.sweep.main; assert 'ray' not in sys.modules, 'ray imported'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_missing_ray_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, tiny_conf: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as without the package
    with pytest.raises(ImportError, match=r'pip install "sb3_drag\[sweep\]"'):
        require_ray()
    sweep = write_sweep(
        tmp_path / "s.yml", envs=[MAZE1], methods=["rig"], seeds=1, conf_file=str(tiny_conf), out=str(tmp_path / "out")
    )
    assert sweep_main([str(sweep)]) == 2
    assert 'pip install "sb3_drag[sweep]"' in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing written before the check


# --- sweep files -> trials --------------------------------------------------------------------


@pytest.mark.parametrize("value", [0.05, 1e-6, float("inf"), 10, True, "prior", [16, 32], {"every": 5000}])
def test_format_value_reads_back_through_train_py(value: Any) -> None:
    assert parse_value(format_value(value)) == value


def test_grid_and_variants_expand_into_train_py_commands(tmp_path: Path) -> None:
    spec = parse_sweep(
        {
            "envs": [MAZE1, MAZE2], "methods": ["drag"], "seeds": [3, 5],
            "grid": {"representation.lam": [10, 100], "representation.tau": [0.05, 1]},
            "variants": [{"method": "rig"}, {"name": "skewfit_a2", "method": "skewfit", "hyperparams": {"representation.alpha": -2}}],
            "hyperparams": {"batch_size": 128}, "env_kwargs": {"image_size": 48}, "eval_episodes": 50,
        },
        "grid", out=tmp_path / "out",
    )  # fmt: skip
    names = ["drag_lam10_tau0.05", "drag_lam10_tau1", "drag_lam100_tau0.05", "drag_lam100_tau1", "rig", "skewfit_a2"]
    assert [v.name for v in spec.variants] == names
    trials = spec.trials()
    assert len(trials) == 2 * len(names) * 2 and len({t.name for t in trials}) == len(trials)
    trial = next(t for t in trials if t.variant == "drag_lam100_tau0.05" and t.env == MAZE2 and t.seed == 5)
    assert trial.name == "sb3_drag-PixelMaze2-v0__drag_lam100_tau0.05__td3__5"
    args = parse_args(list(trial.train_flags))  # the flags as train.py reads them
    assert (args.algo, args.method, args.env, args.seed) == ("td3", "drag", MAZE2, 5)
    assert args.hyperparams == {"batch_size": 128, "representation.lam": 100, "representation.tau": 0.05}
    assert args.env_kwargs == {"image_size": 48} and args.eval_episodes == 50
    assert Path(args.log_folder) == (tmp_path / "out" / "runs" / "drag_lam100_tau0.05").absolute()
    skewfit = parse_args(list(next(t for t in trials if t.variant == "skewfit_a2").train_flags))
    assert skewfit.hyperparams == {"batch_size": 128, "representation.alpha": -2}
    # no n_timesteps in the sweep: the yml's (zoo_configs/td3.yml), a checkpoint every tenth of it
    expected = yaml.safe_load((ZOO_CONFIGS / "td3.yml").read_text())["default"]["n_timesteps"]
    assert trial.n_timesteps == expected and trial.save_freq == expected // 10
    assert Trial.from_dict(json.loads(json.dumps(trial.to_dict()))) == trial


@pytest.mark.parametrize(
    ("entries", "match"),
    [
        ({"envs": [MAZE1], "methods": ["rig"], "seed": 1}, "unknown key 'seed'; did you mean 'seeds'"),
        ({"envs": [MAZE1], "methods": ["dreg"], "seeds": 1}, "unknown value 'dreg'; did you mean 'drag'"),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": 1, "algos": "ppo"}, r"algos: unknown value 'ppo' .*td3, sac, tqc"),
        ({"methods": ["rig"], "seeds": 1}, "missing key 'envs'"),
        ({"envs": [MAZE1], "seeds": 1}, "no variant to run"),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": [-1]}, "integer >= 0"),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": 0}, "must be >= 1"),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": [1, 1]}, "each seed once"),
        (
            {"envs": [MAZE1], "methods": ["rig"], "variants": [{"method": "rig"}], "seeds": 1},
            r"duplicate variant names \['rig'\]",
        ),
        ({"envs": [MAZE1], "methods": ["drag"], "grid": {"representation.lam": 10}, "seeds": 1}, "non-empty list of values"),
        ({"envs": [MAZE1], "variants": [{"hyperparams": {}}], "seeds": 1}, r"variants\[0\] must be a mapping with a 'method'"),
        ({"envs": [MAZE1], "variants": [{"name": "a/b", "method": "rig"}], "seeds": 1}, "names a folder"),
        (
            {"envs": [MAZE1], "methods": ["rig"], "seeds": 1, "train_args": ["--seed", "3"]},
            r"\['--seed'\] are set by the sweep",
        ),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": 1, "resources_per_trial": {"cpu": 0}}, "cpu must be > 0"),
        ({"envs": [MAZE1], "methods": ["rig"], "seeds": 1, "n_timesteps": 0}, "n_timesteps must be an integer >= 1"),
    ],
)
def test_invalid_sweep_files_are_rejected(entries: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_sweep(entries, "bad")


@pytest.mark.parametrize(
    ("entries", "match"),
    [
        (
            {"methods": ["drag"], "grid": {"representation.lam": [10, float("inf")]}},
            r"variant 'drag_lam.inf'.*lam=inf.*method='rig'",
        ),
        (
            {"methods": ["drag"], "hyperparams": {"representation.lamda": 10}},
            r"-params representation.lamda:10\).*did you mean 'lam'",
        ),
        ({"methods": ["rig"], "envs": ["sb3_drag/PixelMaze9-v0"]}, "unknown env id 'sb3_drag/PixelMaze9-v0'"),
        ({"methods": ["rig"], "hyperparams": {"evaluation.n_goals": 0}}, "evaluation.n_goals must be >= 1, got 0"),
        ({"methods": ["rig"], "hyperparams": {"evaluation.first_eval": 0}}, "evaluation.first_eval must be >= 1 or null"),
    ],
)
def test_trials_are_checked_by_train_py_before_anything_runs(entries: dict[str, Any], match: str) -> None:
    spec = parse_sweep({"envs": [MAZE1], "seeds": 1, **entries}, "bad")
    with pytest.raises(ValueError, match=match):
        spec.trials()


def test_parse_resources() -> None:
    assert parse_resources("cpu=2,gpu=0.25") == {"cpu": 2.0, "gpu": 0.25}
    assert parse_resources("gpu=0.5") == {"cpu": 1.0, "gpu": 0.5}
    for text, match in [
        ("cpu", "malformed item 'cpu'"),
        ("cpu=x", "malformed"),
        ("gpu=-1", "malformed"),
        ("cpu=0", "cpu must be > 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_resources(text)


def test_paper_sweep_files_expand_to_the_paper_protocols() -> None:
    counts = {"main": 5 * 3 * 6, "lambda": 4 * 6 * 6, "m_ablation": 4 * 4 * 6, "tau_ablation": 4 * 9 * 6, "cpu": 3 * 2}
    for name, count in counts.items():
        spec = load_sweep(REPO / "sweeps" / f"{name}.yml")
        trials = spec.trials()
        assert len(trials) == count, name
        assert all(t.n_timesteps == (60_000 if name == "cpu" else 4_000_000) for t in trials)
    lam = load_sweep(REPO / "sweeps" / "lambda.yml")
    assert sorted((v.method, v.hyperparams.get("representation.lam")) for v in lam.variants) == sorted(
        [("drag", lam_) for lam_ in (1, 10, 30, 100, 300)] + [("rig", None)]
    )
    m = load_sweep(REPO / "sweeps" / "m_ablation.yml")
    assert sorted((v.method, v.hyperparams["representation.n_importance_samples"]) for v in m.variants) == sorted(
        [(method, n) for method in ("skewfit", "drag") for n in (1, 10)]
    )
    tau = load_sweep(REPO / "sweeps" / "tau_ablation.yml")
    assert sorted((v.method, v.hyperparams["representation.tau"]) for v in tau.variants) == sorted(
        [(method, t) for method in ("rig", "skewfit", "drag") for t in (1, 0.05, 0.01)]
    )


def test_dry_run_prints_every_trial_and_writes_nothing(
    tmp_path: Path, tiny_conf: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write_sweep(tmp_path / "s.yml", envs=[MAZE1], methods=["rig", "drag"], seeds=2, conf_file=str(tiny_conf))
    assert sweep_main([str(sweep), "--dry-run", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "4 trials, 0 finished, 4 to run" in out and out.count(": new run") == 4
    commands = [line.split() for line in out.splitlines() if line.startswith("python train.py")]
    assert len(commands) == 4 and all(c[c.index("--save-freq") + 1] == "30" for c in commands)  # a tenth of 300
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("flags", "match"),
    [
        (["--address", "auto", "--num-cpus", "2"], "size a local Ray instance; drop them with --address"),
        (["--num-cpus", "0"], "--num-cpus must be >= 1"),
        (["--resources-per-trial", "gpu"], "malformed item 'gpu'"),
    ],
)
def test_cli_rejects_bad_flags(
    flags: list[str], match: str, tmp_path: Path, tiny_conf: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write_sweep(
        tmp_path / "s.yml", envs=[MAZE1], methods=["rig"], seeds=1, conf_file=str(tiny_conf), out=str(tmp_path / "out")
    )
    assert sweep_main([str(sweep), *flags]) == 2
    assert match in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_report_of_a_folder_without_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep_main(["report", str(tmp_path)]) == 2
    assert "is not a sweep output folder" in capsys.readouterr().err


# --- one trial on disk, without Ray ------------------------------------------------------------


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Trial]:
    """A one-trial sweep file and its trial, run to the end by ``run_trial`` (a real train.py run)."""
    folder = tmp_path_factory.mktemp("one")
    conf = folder / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY_CONFIG))
    sweep = write_sweep(
        folder / "one.yml",
        envs=[MAZE1],
        methods=["drag"],
        seeds=[7],
        save_freq=100,
        conf_file=str(conf),
        out=str(folder / "out"),
    )
    (trial,) = load_sweep(sweep).trials()
    assert trial_state(trial).status == "new"
    result = run_trial(trial)
    assert result == {
        "status": "finished",
        "timesteps": 304,
        "run_dir": str(find_run_dir(trial)),
    }  # 300 rounded up to train_freq 8
    return sweep, trial


def test_run_trial_skips_a_finished_run_and_resumes_a_longer_budget(finished: tuple[Path, Trial], tmp_path: Path) -> None:
    _, trial = finished
    run_dir = find_run_dir(trial)
    assert run_dir is not None and yaml.safe_load((run_dir / DONE_MARKER).read_text())["step"] == 304
    final_model = run_dir / "sb3_drag-PixelMaze1-v0.zip"
    stamp = final_model.stat().st_mtime_ns
    # again, while another process holds the trial's lock: it waits for it, then skips (nothing launched)
    results: list[dict[str, Any]] = []
    reports: list[dict[str, Any]] = []
    with open(trial_file(trial, ".lock"), "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        waiting = threading.Thread(target=lambda: results.append(run_trial(trial, report=reports.append)))
        waiting.start()
        time.sleep(1.0)
        assert waiting.is_alive() and reports[-1] == {"status": "waiting"}
    waiting.join(timeout=60)
    assert results == [{"status": "skipped", "timesteps": 304, "run_dir": str(run_dir)}]
    assert final_model.stat().st_mtime_ns == stamp and len(read_record(trial)["attempts"]) == 1
    # a longer budget for the same trial: resumed from its last checkpoint, in the same run folder
    longer = Trial.from_dict({**trial.to_dict(), "n_timesteps": 600, "keep_checkpoints": False})
    assert trial_state(longer) == TrialState("resume", run_dir, 304)
    assert run_trial(longer)["status"] == "finished"
    attempts = read_record(longer)["attempts"]
    assert [(a["start_step"], a["end_step"], a["returncode"]) for a in attempts] == [(0, 304, 0), (304, 600, 0)]
    commands = (run_dir / "sb3_drag-PixelMaze1-v0" / "command.txt").read_text().splitlines()
    assert len(commands) == 2 and "--resume" in commands[1]
    with np.load(run_dir / "evaluations.npz") as data:  # one history across both attempts, none repeated
        steps = list(data["timesteps"])
        assert steps == sorted(set(steps)) and {150, 300, 450, 600} <= set(steps)
    # keep_checkpoints: false -> the checkpoint is gone, the marker still says finished ...
    assert not (run_dir / "checkpoints").exists() and trial_state(longer) == TrialState("finished", run_dir, 600)
    # ... but such a run cannot be extended any more
    blocked = Trial.from_dict({**longer.to_dict(), "n_timesteps": 900})
    assert trial_state(blocked) == TrialState("blocked", run_dir, 600)
    with pytest.raises(TrialError, match="cannot be extended; lower n_timesteps, or move"):
        run_trial(blocked)
    # a run folder with neither marker nor checkpoint (a crash before the first one) is started over
    copy = tmp_path / "runs" / "td3" / run_dir.name
    shutil.copytree(run_dir, copy)
    (copy / DONE_MARKER).unlink()
    assert trial_state(Trial.from_dict({**trial.to_dict(), "log_folder": str(tmp_path / "runs")})) == TrialState(
        "restart", copy, None
    )


def test_relaunching_a_finished_sweep_needs_no_ray_and_writes_the_report(
    finished: tuple[Path, Trial], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep, trial = finished
    monkeypatch.setitem(sys.modules, "ray", None)  # nothing to run: Ray is not even imported
    assert sweep_main([str(sweep)]) == 0
    assert f"{trial.name}: finished: skipped" in capsys.readouterr().out
    out = Path(trial.out)
    report = (out / "report.md").read_text()
    assert "1 of 1 trials finished" in report and "| PixelMaze1-v0 | drag | 1/1 |" in report
    (row,) = json.loads((out / "results.json").read_text())
    with np.load(find_run_dir(trial) / "evaluations.npz") as data:
        assert row["final_coverage"] == pytest.approx(data["successes"][-1].mean())
        assert row["best_coverage"] == pytest.approx(data["successes"].mean(axis=1).max())
    # the variants are plain methods: exactly python -m sb3_drag.plots's figures
    for name in ("coverage", "latent_map_PixelMaze1-v0_drag", "weight_map_PixelMaze1-v0", "prior_samples_PixelMaze1-v0"):
        assert (out / "plots" / f"{name}.png").is_file() and f"plots/{name}.png" in report


# --- Ray Tune: a killed trial is retried / resumed, finished ones are skipped ------------------


@pytest.fixture()
def ray_temp_dir(tmp_path: Path) -> Iterator[Path]:
    """Ray's temporary folder: tmp_path when short enough for Ray's unix sockets (107 bytes), else /tmp/rayXXXX."""
    if len(str(tmp_path)) < 40:
        yield tmp_path / "ray"
        return
    folder = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def launch(sweep: Path, ray_temp_dir: Path) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "sb3_drag.zoo.sweep", str(sweep), "--num-cpus", "2", "--temp-dir", str(ray_temp_dir)]
    return subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def kill_after_checkpoint(sweep: subprocess.Popen[str], trial: Trial, above: int) -> int:
    """SIGKILL the trial's train.py once it has a checkpoint past ``above``; returns the step it will resume from."""
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        assert sweep.poll() is None, f"the sweep ended before {trial.name} wrote a checkpoint: {sweep.communicate()[0]}"
        run_dir = find_run_dir(trial)
        step = None if run_dir is None else latest_checkpoint_step(run_dir / "checkpoints")
        if step is not None and step > above:
            pid = int(trial_file(trial, ".lock").read_text().split()[0])
            os.kill(pid, signal.SIGKILL)
            time.sleep(1.0)  # let the process die; its last checkpoint is what a retry resumes
            resumed_from = latest_checkpoint_step(run_dir / "checkpoints")
            assert resumed_from is not None and above < resumed_from < trial.n_timesteps
            return resumed_from
        time.sleep(0.05)
    raise AssertionError(f"{trial.name} wrote no checkpoint past step {above} in time")


@pytest.mark.slow
def test_ray_sweep_resumes_a_killed_trial_and_skips_finished_ones(tmp_path: Path, tiny_conf: Path, ray_temp_dir: Path) -> None:
    entries = {
        "name": "tiny", "out": str(tmp_path / "out"), "envs": [MAZE1], "methods": ["rig"], "seeds": 2,
        "variants": [{"method": "drag", "hyperparams": {"representation.lam": 10}}],
        "n_timesteps": 1000, "eval_freq": 250, "save_freq": 200, "conf_file": str(tiny_conf), "max_failures": 0,
    }  # fmt: skip
    sweep = write_sweep(tmp_path / "tiny_sweep.yml", **entries)
    trials = {t.name: t for t in load_sweep(sweep).trials()}
    victim = trials["sb3_drag-PixelMaze1-v0__drag_lam10__td3__0"]
    others = [t for name, t in trials.items() if name != victim.name]

    # 1st launch, no retries: the killed trial fails, the three others finish
    first = launch(sweep, ray_temp_dir)
    killed_at = kill_after_checkpoint(first, victim, above=0)
    output = first.communicate(timeout=600)[0]
    assert first.returncode == 1, output
    assert victim.name in output and "run the same command again to resume them" in output
    assert any(ray_temp_dir.iterdir())  # the local Ray instance lived there
    assert trial_state(victim).status == "resume" and trial_state(victim).step == killed_at
    assert [a["returncode"] for a in read_record(victim)["attempts"]] == [-signal.SIGKILL]
    done = {}
    for trial in others:
        state = trial_state(trial)
        assert state.status == "finished" and state.step is not None and state.step >= 1000
        assert [a["returncode"] for a in read_record(trial)["attempts"]] == [0]
        done[trial.name] = (state.run_dir, (state.run_dir / DONE_MARKER).stat().st_mtime_ns)

    # 2nd launch with one retry: the killed trial resumes; killed again, Ray Tune retries it from its new checkpoint
    write_sweep(sweep, **{**entries, "max_failures": 1})
    second = launch(sweep, ray_temp_dir)
    killed_again = kill_after_checkpoint(second, victim, above=killed_at)
    output = second.communicate(timeout=600)[0]
    assert second.returncode == 0, output
    assert f"{victim.name}: resume from step {killed_at}" in output and output.count("finished: skipped") == 3
    for trial in others:  # skipped: not launched, files untouched
        run_dir, stamp = done[trial.name]
        assert trial_state(trial).run_dir == run_dir and (run_dir / DONE_MARKER).stat().st_mtime_ns == stamp
        assert len(read_record(trial)["attempts"]) == 1
        assert len((run_dir / "sb3_drag-PixelMaze1-v0" / "command.txt").read_text().splitlines()) == 1
    attempts = read_record(victim)["attempts"]
    assert [(a["start_step"], a["returncode"]) for a in attempts] == [
        (0, -signal.SIGKILL),
        (killed_at, -signal.SIGKILL),
        (killed_again, 0),
    ]
    state = trial_state(victim)
    assert state.status == "finished" and state.step is not None and state.step >= 1000
    assert len(list((Path(victim.log_folder) / "td3").glob("sb3_drag-PixelMaze1-v0_*"))) == 2  # its run folder, and seed 1's
    commands = (state.run_dir / "sb3_drag-PixelMaze1-v0" / "command.txt").read_text().splitlines()
    assert len(commands) == 3 and all(f"--resume {state.run_dir}" in c for c in commands[1:])
    config = yaml.safe_load((state.run_dir / "sb3_drag-PixelMaze1-v0" / "config.yml").read_text())
    assert config["representation"]["method"] == "drag" and config["representation"]["lam"] == 10
    # the resumed run evaluated at the same steps as an uninterrupted one
    uninterrupted = done["sb3_drag-PixelMaze1-v0__drag_lam10__td3__1"][0]
    with np.load(state.run_dir / "evaluations.npz") as resumed, np.load(uninterrupted / "evaluations.npz") as whole:
        np.testing.assert_array_equal(resumed["timesteps"], whole["timesteps"])
        assert {250, 500, 750, 1000} <= set(resumed["timesteps"])

    # the report: every trial finished; its numbers are the runs' evaluations
    out = tmp_path / "out"
    assert "4 of 4 trials finished" in (out / "report.md").read_text()
    rows = {r["trial"]: r for r in json.loads((out / "results.json").read_text())}
    for name, trial in trials.items():
        with np.load(trial_state(trial).run_dir / "evaluations.npz") as data:
            assert rows[name]["final_coverage"] == pytest.approx(data["successes"][-1].mean())
    # a hyperparameter variant: coverage and aggregates compare the variants, each variant has its own figures
    for name in ("coverage", "aggregates", "rig/latent_map_PixelMaze1-v0_rig", "drag_lam10/latent_map_PixelMaze1-v0_drag"):
        assert (out / "plots" / f"{name}.png").is_file(), name
