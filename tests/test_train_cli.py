"""train.py: flags and yml, the rl-zoo log layout, bad input, checkpoints and exact resume.

The layout smoke test and the bad-input table run by default; the subprocess runs that are
killed and resumed are marked slow.
"""

from __future__ import annotations

import errno
import inspect
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.logger import CSVOutputFormat
from stable_baselines3.common.monitor import load_results
from stable_baselines3.common.save_util import load_from_zip_file, save_to_zip_file

from sb3_drag import CoverageEvalCallback, DRAGBuffer, LatentGoalWrapper, Representation, RepresentationSchedule
from sb3_drag.checks import UsageError
import sb3_drag.zoo.cli.checkpoint as checkpoint_files
from sb3_drag.zoo.cli import main
from sb3_drag.zoo.cli.arguments import parse_args
from sb3_drag.zoo.cli.checkpoint import read_checkpoint, verify_checkpoint
from sb3_drag.zoo.cli.logs import ProgressCSVOutputFormat
from sb3_drag.envs.registration import POINT_MAZE_IDS
from sb3_drag.plain import load_arrays
from sb3_drag.zoo.config import N_EVAL_ENVS, build_experiment_config, load_experiment_config, resolve_section
from sb3_drag.zoo.results import REPRESENTATION_FILE
from sb3_drag.zoo.yml import parse_key_values, parse_value
from latent_agent import TINY_YML_REPRESENTATION

REPO = Path(__file__).resolve().parents[1]
TRAIN = REPO / "train.py"
ENV_ID = "sb3_drag/PixelMaze1-v0"
ENV_NAME = "sb3_drag-PixelMaze1-v0"
#: the default config (zoo_configs/td3.yml) made fast: tiny phases and evaluations
FAST = [
    "-params", "learning_starts:500", "buffer_size:2000", "representation_schedule.every:500",
    "representation.n_epochs:1", "representation.train_size:200",
    "--eval-freq", "750", "--eval-episodes", "20", "--n-eval-envs", "20",
]  # fmt: skip
#: a config for the resume tests: 32 px, tiny networks, a phase every 200 steps
TINY = {
    "default": {
        "n_timesteps": 800,
        "learning_starts": 100,
        "batch_size": 32,
        "buffer_size": 2000,
        "train_freq": 4,
        "gradient_steps": 1,
        "noise_type": "normal",
        "policy_kwargs": {"net_arch": [32, 32]},
        "env_kwargs": {"image_size": 32},
        "representation": dict(TINY_YML_REPRESENTATION),
        "representation_schedule": {"every": 200},
        "evaluation": {"n_goals": 16, "eval_freq": 300, "n_eval_envs": 16},
    }
}


def run_train(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(TRAIN), "--num-threads", "1", "--device", "cpu", *args],
        cwd=cwd, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def load_model(path: Path) -> TD3:
    """A saved model without its env (a DRAGBuffer needs one, so load it with a plain buffer)."""
    return TD3.load(path, device="cpu", custom_objects={"replay_buffer_class": None, "replay_buffer_kwargs": {}})


def write_tiny_conf(folder: Path) -> Path:
    path = folder / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY))
    return path


# --- values and yml -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.001", 0.001), ("1e-3", 0.001), ("-2e-6", -2e-6), ("1e5", 100000.0), ("256", 256), ("true", True),
        ("null", None), ("[64, 64]", [64, 64]), ("{a: 1}", {"a": 1}), ("(4, 'step')", (4, "step")),
        ("dict(net_arch=[64, 64])", {"net_arch": [64, 64]}), ("sb3_drag.DRAGBuffer", "sb3_drag.DRAGBuffer"),
        ("__import__('os').getcwd()", "__import__('os').getcwd()"),  # never evaluated
    ],
)  # fmt: skip
def test_parse_value_reads_yml_and_python_literals_without_eval(text: str, expected: object) -> None:
    assert parse_value(text) == expected and type(parse_value(text)) is type(expected)


def test_parse_key_values_keeps_dotted_keys_and_rejects_malformed_items() -> None:
    assert parse_key_values(["representation.lam:10", "train_freq:[4, step]"], "-params") == {
        "representation.lam": 10,
        "train_freq": [4, "step"],
    }
    for item, match in [("lam", "malformed item"), (":3", "malformed item"), ("net_arch:[1, 2", "malformed value")]:
        with pytest.raises(UsageError, match=match):
            parse_key_values([item], "-params")


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_the_cpu_evaluations_of_the_mujoco_envs_are_sized_to_their_renderers(algo: str) -> None:
    """A run's evaluations are at most half its training steps in software-rendered env steps
    (evaluations x goals x horizon; an evaluation step renders but makes no gradient step), as the yml says."""
    for env_id in ["sb3_drag/PixelReachHardWalls-v0", *POINT_MAZE_IDS]:
        config = load_experiment_config(REPO / "zoo_configs" / f"{algo}.yml", env_id, algo, "drag")
        evaluation, horizon = config.evaluation, gym.spec(env_id).max_episode_steps
        n_evaluations = config.n_timesteps // evaluation["eval_freq"] + bool(evaluation.get("first_eval"))
        assert n_evaluations >= 2 and evaluation["n_goals"] * horizon * n_evaluations <= config.n_timesteps // 2, env_id
        if (
            env_id in POINT_MAZE_IDS
        ):  # the UMaze draws its ball larger and white (representation-screen); the others as they are
            ball = {"ball_scale": 2.0, "ball_rgba": [1.0, 1.0, 1.0, 1.0]} if "UMaze" in env_id else {}
            assert config.pixel_env_kwargs == {"image_size": 48, **ball}
    arm = load_experiment_config(REPO / "zoo_configs" / f"{algo}.yml", "sb3_drag/PixelReachHardWalls-v0", algo, "drag")
    assert arm.pixel_env_kwargs == {"fast_rendering": True, "image_size": 64}
    assert arm.n_timesteps == (100_000 if algo == "td3" else 50_000)  # the td3 runs of benchmarks/results/arm-rl


@pytest.mark.parametrize("algo", ["td3", "sac", "tqc"])
@pytest.mark.parametrize("method", ["rig", "skewfit", "drag"])
def test_shipped_configs_load_for_every_method(algo: str, method: str) -> None:
    for env_id, latent_dim in [(ENV_ID, 2), ("sb3_drag/PixelReachHardWalls-v0", 3)]:
        config = load_experiment_config(REPO / "zoo_configs" / f"{algo}.yml", env_id, algo, method)
        rep = config.representation
        assert rep.method == method and rep.latent_dim == latent_dim
        assert "image_size" not in config.env_kwargs and config.pixel_env_kwargs["image_size"] == rep.image_size
        assert config.replay_buffer_class == "sb3_drag.DRAGBuffer"
        radius = 0.45 if (algo, env_id) == ("td3", "sb3_drag/PixelReachHardWalls-v0") else 0.15  # δ in latent units
        assert config.latent_reward["distance_threshold"] == radius and config.goal_strategy == "prior"
        assert config.latent_reward["new_goal_on_success"] == (algo == "td3")  # the cpu default's fix of the plateau
        first = 5000 if algo == "tqc" else None  # the paper's first phase; the cpu scale's comes at learning_starts
        assert config.representation_schedule == RepresentationSchedule(
            every=5000, until=300_000, every_after=10_000, first=first
        )
        assert rep.align_latents == rep.standardize_latents == (algo != "tqc")  # cpu-scale fixes, off at the paper scale
        beta = 2.0 if algo == "tqc" else 0.7  # the paper's β at 82 px; scaled to the pixel count at 48 px
        assert (rep.beta, rep.tau, rep.n_importance_samples, rep.train_size, rep.batch_size) == (beta, 0.05, 1, 1000, 100)
        # the arm's learned-σ likelihood at the cpu scale sets λ and α in units of the per-sample spread
        spread = algo != "tqc" and "Reach" in env_id
        assert rep.weight_scale == ("spread" if spread else "nats")
        if method == "drag":
            # the paper's 2e-6 at the paper scale; the cpu scale has ~200x fewer weighter steps
            assert (rep.lam, rep.weighter_lr) == (2.5 if spread else 100.0, 2e-6 if algo == "tqc" else 1e-4)
        if method == "skewfit":  # the paper's α; −1/λ at the cpu scale, where −1 collapses the VAE
            assert rep.alpha == (-1.0 if algo == "tqc" else -0.5 if spread else -0.01)


def test_tqc_config_is_the_paper_scale_and_td3_the_cpu_scale() -> None:
    tqc = load_experiment_config(REPO / "zoo_configs" / "tqc.yml", ENV_ID, "tqc", "drag")
    kw = tqc.algo_kwargs
    assert (kw["batch_size"], kw["gamma"], kw["tau"], kw["learning_starts"], kw["buffer_size"], kw["learning_rate"]) == (
        2000, 0.98, 0.05, 2500, 1_000_000, 1e-3,
    )  # fmt: skip
    assert tqc.policy_kwargs["net_arch"] == [512, 512, 512]
    rep = tqc.representation
    assert (rep.image_size, rep.channels, rep.dense, rep.n_epochs) == (82, (32, 64, 128, 256), (512, 128), 50)
    td3 = load_experiment_config(REPO / "zoo_configs" / "td3.yml", ENV_ID, "td3", "drag")
    assert td3.representation.image_size == 48 and td3.representation.channels == (32, 64, 128)
    assert td3.algo_kwargs["batch_size"] == 256 and td3.policy_kwargs["net_arch"] == [256, 256]
    assert (td3.algo_kwargs["train_freq"], td3.algo_kwargs["gradient_steps"]) == (4, 2)
    assert td3.algo_kwargs["buffer_size"] >= td3.n_timesteps


def test_latent_reward_and_evaluation_take_the_defaults_of_the_classes_they_configure() -> None:
    config = build_experiment_config(resolve_section({"n_timesteps": 10}, "drag"), "td3")
    for block, cls in [(config.latent_reward, LatentGoalWrapper), (config.evaluation, CoverageEvalCallback)]:
        parameters = inspect.signature(cls).parameters
        assert {key: value for key, value in block.items() if key in parameters} == {
            key: parameters[key].default for key in block if key in parameters
        }
    assert config.latent_reward == {
        "distance_threshold": 0.15,
        "reward_type": "sparse",
        "terminate_on_success": False,
        "new_goal_on_success": False,
        "match_success_radius": False,
    }
    assert (config.evaluation["n_goals"], config.evaluation["goal_seed"], config.evaluation["first_eval"]) == (1000, 0, None)
    assert config.evaluation["n_eval_envs"] == N_EVAL_ENVS and "image_size" not in config.env_kwargs


def test_method_block_then_params_then_flags_override_the_section() -> None:
    section = {
        "n_timesteps": 10,
        "representation": {"image_size": 48, "lam": 1.0},
        "methods": {"drag": {"representation": {"lam": 50.0}}, "rig": {"batch_size": 7}},
    }
    resolved = resolve_section(section, "drag")
    assert resolved["representation"] == {"image_size": 48, "lam": 50.0, "method": "drag"} and "methods" not in resolved
    assert "batch_size" not in resolved
    args = parse_args(
        [
            "-params",
            "representation.lam:3.0",
            "n_timesteps:5",
            "-n",
            "99",
            "--env-kwargs",
            "image_size:48",
            "--eval-episodes",
            "7",
        ]
    )
    resolved = resolve_section(section, "drag", args.overrides())
    assert resolved["representation"]["lam"] == 3.0 and resolved["n_timesteps"] == 99  # the flag after -params
    assert resolved["env_kwargs"] == {"image_size": 48} and resolved["evaluation"] == {"n_goals": 7}
    assert resolve_section(section, "rig")["batch_size"] == 7


def test_progress_csv_resume_keeps_the_rows_before_the_checkpoint(tmp_path: Path) -> None:
    path = str(tmp_path / "progress.csv")
    first = ProgressCSVOutputFormat(path)
    for step in range(3):
        first.write({"time/total_timesteps": step}, {"time/total_timesteps": None})
    first.write(
        {"time/total_timesteps": 3, "eval/success_coverage": 0.5},
        {"time/total_timesteps": None, "eval/success_coverage": None},
    )
    first.close()
    resumed = ProgressCSVOutputFormat(path, keep_rows=2)  # checkpoint after 2 rows: rows 3-4 are replayed
    assert resumed.rows == 2
    resumed.write({"time/total_timesteps": 2, "train/loss": 1.0}, {"time/total_timesteps": None, "train/loss": None})
    resumed.close()
    lines = Path(path).read_text().splitlines()
    assert lines[0].split(",") == ["time/total_timesteps", "eval/success_coverage", "train/loss"]
    assert [line.split(",")[0] for line in lines[1:]] == ["0", "1", "2"]
    assert isinstance(resumed, CSVOutputFormat)


# --- one real run: the rl-zoo layout -------------------------------------------------------------


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``python train.py --algo td3 --method drag`` (default config, made fast) with checkpoints and TensorBoard."""
    cwd = tmp_path_factory.mktemp("smoke")
    result = run_train(
        "--algo", "td3", "--method", "drag", "-n", "1500", "--seed", "3", "--save-freq", "500", "-tb", "tb", *FAST, cwd=cwd
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "Success coverage:" in result.stdout and f"logs/td3/{ENV_NAME}_1" in result.stdout
    return cwd / "logs" / "td3" / f"{ENV_NAME}_1"


def test_default_run_writes_the_rl_zoo_layout(finished_run: Path) -> None:
    run = finished_run
    for name in ["config.yml", "args.yml", "command.txt"]:
        assert (run / ENV_NAME / name).is_file()
    for name in ["evaluations.npz", "best_model.zip", f"{ENV_NAME}.zip", "representation.pt", "0.monitor.csv", "progress.csv"]:
        assert (run / name).is_file(), name
    args = yaml.safe_load((run / ENV_NAME / "args.yml").read_text())
    assert {k: args[k] for k in ("algo", "method", "env", "seed", "n_timesteps")} == {
        "algo": "td3", "method": "drag", "env": ENV_ID, "seed": 3, "n_timesteps": 1500,
    }  # fmt: skip
    assert args["env_kwargs"] == {"image_size": 48}
    assert (run / ENV_NAME / "command.txt").read_text().startswith("python train.py --num-threads 1")
    # config.yml is the resolved section, and loads back as a -conf file
    config = yaml.safe_load((run / ENV_NAME / "config.yml").read_text())
    assert config["representation"]["method"] == "drag" and config["representation"]["n_epochs"] == 1
    assert config["learning_starts"] == 500 and config["policy_kwargs"]["net_arch"] == [256, 256]
    reloaded = load_experiment_config(run / ENV_NAME / "config.yml", ENV_ID, "td3", "drag")
    assert reloaded.to_section() == config
    with np.load(run / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [750, 1500])
        assert data["successes"].shape == (2, 20) and data["results"].shape == (2, 20)
    monitor = load_results(str(run))  # SB3's reader, as rl-zoo's plot_train uses
    assert len(monitor) == 1500 // 50 and "is_success" in monitor.columns
    model = load_model(run / f"{ENV_NAME}.zip")
    assert model.num_timesteps == 1500
    assert Representation.load(run / "representation.pt").n_phases == 3
    checkpoint = read_checkpoint(run / "checkpoints")
    assert checkpoint.meta["step"] == 1500 and checkpoint.meta["buffer_transitions"] == 1500
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["latest.yml", "step_0000001000", "step_0000001500"]
    assert verify_checkpoint(run / "checkpoints" / "step_0000001500") is None
    assert list((run.parents[2] / "tb" / ENV_NAME / "TD3_1").glob("events.out.tfevents.*"))


def test_trained_agent_continues_in_a_new_run(finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    agent = finished_run / f"{ENV_NAME}.zip"
    argv = ["--num-threads", "1", "--device", "cpu", "--verbose", "0", "-i", str(agent), "-n", "600", "--seed", "4", *FAST]
    assert main(argv) == 0
    run = tmp_path / "logs" / "td3" / f"{ENV_NAME}_1"
    assert load_model(run / f"{ENV_NAME}.zip").num_timesteps == 600  # rl-zoo's -i: counters restart
    before, after = Representation.load(finished_run / "representation.pt"), Representation.load(run / "representation.pt")
    assert after.n_phases == before.n_phases + 1  # the encoder kept training from the agent's
    assert yaml.safe_load((run / ENV_NAME / "args.yml").read_text())["trained_agent"] == str(agent)
    with np.load(run / "evaluations.npz") as data:  # shorter than --eval-freq: one evaluation at the end
        np.testing.assert_array_equal(data["timesteps"], [600])


def test_resume_of_a_config_written_before_a_default_was_added(
    finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A config.yml that lacks keyword defaults added since (as older versions wrote it) is no edit, twice over."""
    run = tmp_path / "logs" / "td3" / finished_run.name
    shutil.copytree(finished_run, run)
    config_file = run / ENV_NAME / "config.yml"
    config = yaml.safe_load(config_file.read_text())
    del config["evaluation"]["deterministic"]  # CoverageEvalCallback's default
    config_file.write_text(yaml.safe_dump(config))
    monkeypatch.chdir(tmp_path)
    for n in ("2000", "2500"):
        assert main(["--num-threads", "1", "--resume", str(run), "-n", n]) == 0


# --- bad input: exit code 2, one line on stderr, nothing written ----------------------------------


def _resume_copy(finished_run: Path, tmp: Path, edit: str) -> Path:
    run = tmp / "logs" / "td3" / finished_run.name
    if not run.exists():
        shutil.copytree(finished_run, run)
    if edit == "no_checkpoint":
        shutil.rmtree(run / "checkpoints")
    elif edit == "truncated_args":
        (run / ENV_NAME / "args.yml").write_text("algo: td3\n")
    elif edit == "edited_config":
        config_file = run / ENV_NAME / "config.yml"
        config = yaml.safe_load(config_file.read_text())
        config["representation"]["lam"] = 10.0
        config_file.write_text(yaml.safe_dump(config))
    return run


BAD_INPUTS = [
    ("unknown_algo", ["--algo", "td4"], "did you mean 'td3'"),
    ("on_policy_algo", ["--algo", "ppo"], "needs an off-policy algorithm, as its methods live in a replay buffer"),
    ("unknown_method", ["--method", "drog"], "did you mean 'drag'"),
    ("unknown_env", ["--env", "sb3_drag/PixelMaze7-v0"], "unknown env id"),
    ("unknown_yml_key", ["-params", "learning_rat:0.01"], "did you mean 'learning_rate'"),
    ("unknown_representation_key", ["-params", "representation.lamda:3"], "did you mean 'lam'"),
    ("malformed_params", ["-params", "policy_kwargs:{net_arch: [64"], "malformed value"),
    ("params_without_colon", ["-params", "batch_size"], "malformed item"),
    ("missing_config_file", ["-conf", "nowhere.yml"], "no such file"),
    ("unwritable_log_folder", ["-f", "a_file/logs"], "is a file, not a folder"),
    ("log_folder_nothing_can_be_created_in", ["-f", "/proc/sb3_drag_logs"], "-f/--log-folder: cannot write to '/proc'"),
    ("vae_image_size", ["--env-kwargs", "image_size:16", "-params", "representation.image_size:16"], "too small"),
    ("env_and_vae_sizes_differ", ["--env-kwargs", "image_size:64"], "image_size is 64 but representation.image_size is 48"),
    ("lam_not_positive", ["-params", "representation.lam:0"], "lam (λ) must be > 0"),
    ("wrong_type", ["-params", "batch_size:many"], "batch_size must be an integer, got 'many'"),
    ("out_of_range", ["-params", "gamma:1.5"], "gamma must be in [0, 1]"),
    (
        "infinite_learning_rate",
        ["-params", "learning_rate:.inf"],
        "'learning_rate' is inf: every number in the config must be finite",
    ),
    ("nan_representation_value", ["-params", "representation.alpha:.nan"], "'representation.alpha' is nan"),
    ("bad_thread_count", ["--phase-threads", "0"], "--phase-threads must be -1"),
    ("negative_seed", ["--seed", "-5"], "--seed must be >= 0, or -1"),
    ("not_a_pixel_env", ["--env", "CartPole-v1"], "CartPole-v1 is not a pixel env"),
    ("zero_width_network", ["-params", "policy_kwargs.net_arch:[0]"], "net_arch must list layer widths >= 1"),
    ("buffer_smaller_than_an_episode", ["-params", "buffer_size:10"], "cannot hold one whole episode (50 steps)"),
    ("binary_config_file", ["-conf", "a_zip.yml"], "is not a text file"),
    ("tensorboard_log_is_a_file", ["-tb", "a_file/tb"], "-tb/--tensorboard-log: "),
    ("unknown_env_kwarg", ["--env-kwargs", "imagesize:48"], "did you mean 'image_size'"),
    ("unknown_buffer_kwarg", ["-params", "replay_buffer_kwargs.n_sampled_goals:4"], "did you mean 'n_sampled_goal'"),
    ("unknown_latent_reward_key", ["-params", "latent_reward.distance_treshold:0.1"], "did you mean 'distance_threshold'"),
    ("unknown_evaluation_key", ["-params", "evaluation.n_goal:10"], "did you mean 'n_goals'"),
    ("evaluation_wrong_type", ["-params", "evaluation.first_eval:soon"], "first_eval must be an integer or null"),
    ("no_evaluation_goals", ["--eval-episodes", "0"], "--eval-episodes must be >= 1, got 0"),
    ("no_evaluation_goals_in_yml", ["-params", "evaluation.n_goals:0"], "evaluation.n_goals must be >= 1, got 0"),
    ("no_timesteps", ["-n", "0"], "-n/--n-timesteps must be >= 1, got 0"),
    ("absurd_timesteps", ["-params", "n_timesteps:1e100"], "n_timesteps must be in 1..1e+12, got 1e+100"),
    ("zero_log_interval", ["--log-interval", "0"], "--log-interval must be -1 (the default) or >= 1, got 0"),
    ("no_envs", ["--n-envs", "-2"], "--n-envs must be >= 1, got -2"),
    ("unknown_policy_kwarg", ["-params", "policy_kwargs.netarch:[8]"], "did you mean 'net_arch'"),
    ("unknown_class", ["-params", "policy_kwargs.activation_fn:torch.nn.Relu"], "did you mean 'ReLU'"),
    ("unknown_goal_strategy", ["-params", "goal_strategy:svg"], "unknown goal_strategy"),
    ("yml_sets_a_flag", ["-params", "seed:3"], "train.py sets it from --seed"),
    ("unavailable_device", ["--device", "cuda:7" if torch.cuda.is_available() else "cuda"], "--device"),
    ("resume_missing_folder", ["--resume", "logs/td3/nothing_1"], "no such run folder"),
    ("resume_without_checkpoint", ["--resume", "RUN:no_checkpoint"], "has no checkpoint"),
    ("resume_edited_config", ["--resume", "RUN:edited_config", "-n", "3000"], "incompatible config"),
    ("resume_other_method", ["--resume", "RUN:copy", "--method", "rig", "-n", "3000"], "incompatible --method"),
    ("resume_finished_run", ["--resume", "RUN:copy"], "nothing left to train"),
    ("resume_truncated_args", ["--resume", "RUN:truncated_args", "-n", "3000"], "args.yml' is damaged (no method, env, seed)"),
    ("policy_kwargs_not_a_mapping", ["-params", "policy_kwargs:hello"], "policy_kwargs must be a mapping, got 'hello'"),
    ("policy_kwargs_a_number", ["-params", "policy_kwargs:5"], "policy_kwargs must be a mapping, got 5"),
    (
        "learning_rate_beyond_float32",
        ["-params", "learning_rate:1e39"],
        "learning_rate must be > 0 and representable in float32",
    ),
    ("vae_lr_beyond_float32", ["-params", "representation.vae_lr:1e39"], "vae_lr must be > 0 and representable in float32"),
    (
        "weighter_lr_beyond_float32",
        ["-params", "representation.weighter_lr:1e39"],
        "weighter_lr must be > 0 and representable in float32",
    ),
    (
        "buffer_beyond_memory",
        ["-params", "buffer_size:1000000000000"],
        "the run needs ~7.01 PB of memory, more than this machine's",
    ),
    ("eval_goals_beyond_memory", ["--eval-episodes", "1000000000"], "for evaluation.n_goals 1000000000 (--eval-episodes)"),
    (
        "latent_dim_beyond_memory",
        ["-params", "representation.latent_dim:10000000"],
        "x 240 MB per transition (a 48x48x3 frame, 6 latents of representation.latent_dim 10000000); lower it",
    ),
    ("too_many_eval_envs", ["--n-eval-envs", "1000000"], "evaluation.n_eval_envs must be in 1..1024, got 1000000"),
    ("too_many_envs", ["--n-envs", "100000"], "n_envs must be in 1..1024, got 100000"),
    ("duplicate_yml_key", ["-conf", "twice.yml"], "found the key 'batch_size' twice"),
    ("empty_log_folder", ["-f", ""], "-f/--log-folder: the folder is empty"),
    ("trained_agent_missing", ["-i", "agent.zip"], "no such model file"),
    ("trained_agent_without_representation", ["-i", "AGENT"], "no representation.pt beside"),
    ("trained_agent_with_nan_weights", ["-i", "NAN_AGENT", *FAST], "holds NaN/inf (actor."),
]


@pytest.mark.parametrize(("argv", "message"), [case[1:] for case in BAD_INPUTS], ids=[case[0] for case in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    argv: list[str],
    message: str,
    finished_run: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "a_zip.yml").write_bytes(bytes(range(256)))
    (tmp_path / "twice.yml").write_text("default:\n  n_timesteps: 100\n  batch_size: 32\n  batch_size: 64\n")
    argv = [str(_resume_copy(finished_run, tmp_path, a.split(":", 1)[1])) if a.startswith("RUN:") else a for a in argv]
    if "AGENT" in argv:  # a model without its representation.pt
        (tmp_path / "agent").mkdir()
        argv[argv.index("AGENT")] = str(shutil.copy(finished_run / f"{ENV_NAME}.zip", tmp_path / "agent"))
    if "NAN_AGENT" in argv:  # a model whose policy diverged, with its representation
        (tmp_path / "nan_agent").mkdir()
        shutil.copy(finished_run / REPRESENTATION_FILE, tmp_path / "nan_agent")
        data, params, variables = load_from_zip_file(finished_run / f"{ENV_NAME}.zip", device="cpu")
        next(iter(params["policy"].values())).fill_(float("nan"))
        save_to_zip_file(tmp_path / "nan_agent" / "agent.zip", data=data, params=params, pytorch_variables=variables)
        argv[argv.index("NAN_AGENT")] = str(tmp_path / "nan_agent" / "agent.zip")
    monkeypatch.chdir(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    assert main(["--num-threads", "1", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err
    assert message in err
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")} == before  # nothing created or changed


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbled":  # same size, 64 bytes flipped in the middle
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle : middle + 64]) + data[middle + 64 :])
    elif how == "emptied":
        path.write_bytes(b"")
    else:  # binary
        path.write_bytes(bytes(range(256)) * 4)


CHECKPOINT_FILES = ["model.zip", "replay_buffer.npz", "state.pt", "meta.yml", "manifest.yml"]


@pytest.mark.parametrize("how", ["truncated", "garbled", "emptied"])
@pytest.mark.parametrize("name", CHECKPOINT_FILES)
def test_a_damaged_newest_checkpoint_falls_back_to_the_one_before(
    finished_run: Path, tmp_path: Path, name: str, how: str
) -> None:
    run = _resume_copy(finished_run, tmp_path, "copy")
    _damage(run / "checkpoints" / "step_0000001500" / name, how)
    checkpoint = read_checkpoint(run / "checkpoints")
    assert checkpoint.meta["step"] == 1000
    assert len(checkpoint.skipped) == 1 and checkpoint.skipped[0].startswith("step_0000001500: ")


@pytest.mark.parametrize("how", ["truncated", "emptied", "binary"])
def test_a_damaged_pointer_does_not_matter(finished_run: Path, tmp_path: Path, how: str) -> None:
    run = _resume_copy(finished_run, tmp_path, "copy")
    _damage(run / "checkpoints" / "latest.yml", how)
    assert read_checkpoint(run / "checkpoints").meta["step"] == 1500


def test_resume_falls_back_in_one_line_and_refuses_when_nothing_is_intact(
    finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _resume_copy(finished_run, tmp_path, "copy")
    _damage(run / "checkpoints" / "step_0000001500" / "replay_buffer.npz", "garbled")
    monkeypatch.chdir(tmp_path)
    assert main(["--resume", str(run), "-n", "1600", "--num-threads", "1", "--verbose", "0"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == [err.strip()] and "replay_buffer.npz does not match its checksum" in err
    assert "resuming from step_0000001000" in err
    assert load_model(run / f"{ENV_NAME}.zip").num_timesteps == 1600
    for folder in (run / "checkpoints").glob("step_*"):
        _damage(folder / "state.pt", "truncated")
    assert main(["--resume", str(run), "-n", "1700", "--num-threads", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no usable checkpoint" in err


def test_resume_of_a_run_killed_during_its_final_saves_only_writes_them(
    finished_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _resume_copy(finished_run, tmp_path, "copy")
    final = run / f"{ENV_NAME}.zip"
    final.write_bytes(final.read_bytes()[:100])  # a partial zip, as a kill during model.save leaves
    (run / ".tmp_representation_x.pt").write_bytes(b"partial")
    monkeypatch.chdir(tmp_path)
    assert main(["--resume", str(run), "--num-threads", "1", "--verbose", "0"]) == 0
    assert "This session: 0 env steps" in capsys.readouterr().out
    assert load_model(final).num_timesteps == 1500 and not list(run.glob(".tmp_*"))
    with np.load(run / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [750, 1500]
    assert main(["--resume", str(run), "--num-threads", "1"]) == 2  # now complete: nothing left to do
    assert "nothing left to train" in capsys.readouterr().err


def test_a_full_disk_is_one_line_and_leaves_no_temporary_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = write_tiny_conf(tmp_path)
    save_replay_buffer = checkpoint_files.save_replay_buffer
    calls = [0]

    def full_disk_on_second_checkpoint(model: TD3, path: Path) -> None:
        calls[0] += 1
        if calls[0] == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        save_replay_buffer(model, path)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(checkpoint_files, "save_replay_buffer", full_disk_on_second_checkpoint)
    argv = ["-conf", str(conf), "--seed", "3", "--save-freq", "200", "--verbose", "0", "--num-threads", "1", "--device", "cpu"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "the checkpoint at step 200 is kept" in err
    checkpoints = tmp_path / "logs" / "td3" / f"{ENV_NAME}_1" / "checkpoints"
    assert sorted(p.name for p in checkpoints.iterdir()) == ["latest.yml", "step_0000000200"]


def test_bad_input_in_a_real_process(tmp_path: Path) -> None:
    result = run_train("--algo", "td3", "--method", "drag", "-params", "representation.lam:-1", cwd=tmp_path)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.splitlines() == [result.stderr.strip()] and "lam (λ) must be > 0" in result.stderr
    assert list(tmp_path.iterdir()) == []


# --- checkpoints and resume (real subprocesses) --------------------------------------------------


def _wait_for_checkpoint(process: subprocess.Popen[str], checkpoints: Path, min_step: int, timeout: float = 240) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        latest = checkpoints / "latest.yml"
        if latest.is_file() and (step := int(yaml.safe_load(latest.read_text())["step"])) >= min_step:
            return step
        assert process.poll() is None, process.communicate()
        time.sleep(0.02)
    raise AssertionError("no checkpoint in time")


class SavedBuffer(SimpleNamespace):
    """A saved replay buffer's data (``replay_buffer.npz``), read as the buffer's attributes."""

    def size(self) -> int:
        return self.buffer_size if self.full else self.pos


def saved_buffer(path: Path) -> SavedBuffer:
    return SavedBuffer(**{k: v["value"] for k, v in load_arrays(path)["attrs"].items() if "value" in v})


def _final_buffer(run: Path) -> SavedBuffer:
    return saved_buffer(run / "replay_buffer.npz")


@pytest.mark.slow
def test_sigkill_after_a_checkpoint_resumes_and_finishes(tmp_path: Path) -> None:
    conf = write_tiny_conf(tmp_path)
    args = [
        "-conf",
        str(conf),
        "--seed",
        "1",
        "-n",
        "1200",
        "--save-freq",
        "200",
        "--save-replay-buffer",
        "--verbose",
        "0",
        "-tb",
        "tb",
    ]
    run = tmp_path / "logs" / "td3" / f"{ENV_NAME}_1"
    cmd = [sys.executable, str(TRAIN), "--num-threads", "1", "--device", "cpu", *args]
    process = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    step = _wait_for_checkpoint(process, run / "checkpoints", 400)
    process.send_signal(signal.SIGKILL)
    process.communicate()
    checkpoint = read_checkpoint(run / "checkpoints")
    step = checkpoint.meta["step"]
    assert 400 <= step < 1200 and checkpoint.meta["buffer_transitions"] == step
    assert checkpoint.meta["n_phases"] == step // 200
    assert checkpoint.state["eval_callback"]["timesteps"] == list(range(300, step + 1, 300))

    result = run_train("--resume", str(run), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"This session: {1200 - step} env steps" in result.stdout
    buffer = _final_buffer(run)
    assert buffer.size() * buffer.n_envs == 1200
    assert Representation.load(run / "representation.pt").n_phases == 6
    with np.load(run / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [300, 600, 900, 1200])
    assert len(load_results(str(run))) == 1200 // 50  # episodes replayed after the checkpoint are not duplicated
    assert load_model(run / f"{ENV_NAME}.zip").num_timesteps == 1200
    assert len((run / ENV_NAME / "command.txt").read_text().splitlines()) == 2
    assert len(list((tmp_path / "tb" / ENV_NAME / "TD3_1").glob("events.out.tfevents.*"))) == 2  # one per process


@pytest.mark.slow
def test_sigterm_writes_a_checkpoint_and_exits_cleanly(tmp_path: Path) -> None:
    conf = write_tiny_conf(tmp_path)
    run = tmp_path / "logs" / "td3" / f"{ENV_NAME}_1"
    cmd = [sys.executable, str(TRAIN), "--num-threads", "1", "--device", "cpu", "-conf", str(conf), "--seed", "2",
           "-n", "4000", "--save-freq", "200", "--verbose", "0"]  # fmt: skip
    process = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_checkpoint(process, run / "checkpoints", 200)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert "SIGTERM received" in err and "Traceback" not in err
    step = read_checkpoint(run / "checkpoints").meta["step"]
    assert f"Stopped by SIGTERM: checkpoint written at step {step}" in out
    assert f"--resume {run.relative_to(tmp_path)}" in out
    assert 200 <= step < 4000 and (run / f"{ENV_NAME}.zip").is_file()
    result = run_train("--resume", str(run), "-n", str(step + 200), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert load_model(run / f"{ENV_NAME}.zip").num_timesteps == step + 200
    assert yaml.safe_load((run / ENV_NAME / "args.yml").read_text())["n_timesteps"] == step + 200


def _assert_same_runs(run_a: Path, run_b: Path, steps: int, n_phases: int = 4, same_evaluations: bool = True) -> None:
    a, b = _final_buffer(run_a), _final_buffer(run_b)
    assert a.size() * a.n_envs == b.size() * b.n_envs == steps
    rep_a, rep_b = Representation.load(run_a / "representation.pt"), Representation.load(run_b / "representation.pt")
    assert rep_a.n_phases == rep_b.n_phases == n_phases
    np.testing.assert_array_equal(a.frames[:steps], b.frames[:steps])
    for key in ("observation", "achieved_goal", "desired_goal"):
        np.testing.assert_allclose(a.observations[key][:steps], b.observations[key][:steps], atol=1e-6)
        np.testing.assert_allclose(a.next_observations[key][:steps], b.next_observations[key][:steps], atol=1e-6)
    np.testing.assert_allclose(a.actions[:steps], b.actions[:steps], atol=1e-6)
    frames = a.frames[:steps, 0]
    np.testing.assert_allclose(rep_a.encode(frames), rep_b.encode(frames), atol=1e-6)
    with np.load(run_a / "evaluations.npz") as ea, np.load(run_b / "evaluations.npz") as eb:
        np.testing.assert_array_equal(ea["timesteps"], eb["timesteps"])
        if same_evaluations:
            np.testing.assert_array_equal(ea["successes"], eb["successes"])
    assert len(load_results(str(run_a))) == len(load_results(str(run_b))) == steps // 50


@pytest.mark.slow
def test_sigint_during_a_phase_stops_within_a_step_and_resumes_exactly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    conf = write_tiny_conf(tmp_path)
    common = ["-conf", str(conf), "--seed", "5", "--save-replay-buffer", "--verbose", "0"]
    straight = run_train(*common, "-f", "straight", "-n", "800", cwd=tmp_path)
    assert straight.returncode == 0, straight.stderr
    # TINY: a phase at steps 100, 300, 500, 700, each 2 weighter + 2 VAE steps; SIGINT during the
    # first VAE step of the phase at 500, as a Ctrl-C would come
    vae_step, calls, sent = Representation._vae_step, [0], []

    def vae_step_then_sigint(self: Representation, x: torch.Tensor) -> torch.Tensor:
        calls[0] += 1
        if calls[0] == 5:
            sent.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)
        return vae_step(self, x)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(Representation, "_vae_step", vae_step_then_sigint)
    assert main([*common, "-f", "halves", "-n", "800", "--num-threads", "1", "--device", "cpu"]) == 0
    assert time.perf_counter() - sent[0] < 10
    monkeypatch.undo()
    run_a, run_b = (tmp_path / f / "td3" / f"{ENV_NAME}_1" for f in ("straight", "halves"))
    checkpoint = read_checkpoint(run_b / "checkpoints")
    assert checkpoint.meta["step"] == 500 and checkpoint.meta["n_phases"] == 2
    assert checkpoint.state["rep_callback"]["pending_updates"] == 1  # TINY: gradient_steps 1
    resumed = run_train("--resume", str(run_b), "-n", "800", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    _assert_same_runs(run_a, run_b, 800)


def _sigint(sent: list[float]) -> None:
    sent.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)


def _sigint_in_third_refresh(sent: list[float], monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT as the buffer refresh after the phase at 500 (TINY) starts."""
    refresh, calls = DRAGBuffer.refresh_latents, [0]

    def sigint_then_refresh(self: DRAGBuffer, *args: object) -> bool:
        calls[0] += 1
        if calls[0] == 3:
            _sigint(sent)
        return refresh(self, *args)

    monkeypatch.setattr(DRAGBuffer, "refresh_latents", sigint_then_refresh)


def _sigint_in_evaluation(call: int) -> Callable[[list[float], pytest.MonkeyPatch], None]:
    """SIGINT at the 20th step of the ``call``-th evaluation of the run (TINY: 50 steps each)."""

    def send(sent: list[float], monkeypatch: pytest.MonkeyPatch) -> None:
        rollout, calls = CoverageEvalCallback.rollout_goals, [0]

        def rollout_with_sigint(self: CoverageEvalCallback) -> object:
            calls[0] += 1
            if calls[0] == call:
                step, steps = self.eval_env.step, [0]

                def step_then_sigint(actions: np.ndarray) -> object:
                    steps[0] += 1
                    if steps[0] == 20:
                        _sigint(sent)
                    return step(actions)

                monkeypatch.setattr(self.eval_env, "step", step_then_sigint)
            return rollout(self)

        monkeypatch.setattr(CoverageEvalCallback, "rollout_goals", rollout_with_sigint)

    return send


@pytest.mark.slow
@pytest.mark.parametrize(
    ("send", "step", "pending_eval"),
    [(_sigint_in_third_refresh, 500, False), (_sigint_in_evaluation(2), 600, True)],
)
def test_sigint_during_a_refresh_or_an_evaluation_stops_within_seconds_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, send: Callable[..., None], step: int, pending_eval: bool
) -> None:
    conf = write_tiny_conf(tmp_path)
    common = ["-conf", str(conf), "--seed", "5", "--save-replay-buffer", "--verbose", "0"]
    straight = run_train(*common, "-f", "straight", "-n", "800", cwd=tmp_path)
    assert straight.returncode == 0, straight.stderr
    sent: list[float] = []
    monkeypatch.chdir(tmp_path)
    send(sent, monkeypatch)
    assert main([*common, "-f", "halves", "-n", "800", "--num-threads", "1", "--device", "cpu"]) == 0
    assert time.perf_counter() - sent[0] < 10
    monkeypatch.undo()
    run_a, run_b = (tmp_path / f / "td3" / f"{ENV_NAME}_1" for f in ("straight", "halves"))
    checkpoint = read_checkpoint(run_b / "checkpoints")
    assert checkpoint.meta["step"] == step
    assert (checkpoint.state["eval_callback"]["next_eval"] == step) is pending_eval
    assert (checkpoint.state["rep_callback"]["pending_updates"] is not None) is not pending_eval
    resumed = run_train("--resume", str(run_b), "-n", "800", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    # training is exact; an interrupted evaluation reruns after its rollout's gradient update
    _assert_same_runs(run_a, run_b, 800, same_evaluations=not pending_eval)


def test_sigint_during_the_final_evaluation_writes_the_last_steps_checkpoint_and_the_resume_ends_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = write_tiny_conf(tmp_path)
    common = ["-conf", str(conf), "--seed", "5", "-n", "250", "--verbose", "0"]  # TINY: no evaluation before 300
    straight = run_train(*common, "-f", "straight", cwd=tmp_path)
    assert straight.returncode == 0, straight.stderr
    sent: list[float] = []
    monkeypatch.chdir(tmp_path)
    _sigint_in_evaluation(1)(sent, monkeypatch)  # the final evaluation, the run's only one
    assert main([*common, "-f", "halves", "--num-threads", "1", "--device", "cpu"]) == 0
    assert time.perf_counter() - sent[0] < 10 and "Traceback" not in capsys.readouterr().err
    monkeypatch.undo()
    run_a, run_b = (tmp_path / f / "td3" / f"{ENV_NAME}_1" for f in ("straight", "halves"))
    final_step = int(np.load(run_a / "evaluations.npz")["timesteps"][-1])  # 252: the last rollout of 4 steps
    assert read_checkpoint(run_b / "checkpoints").meta["step"] == final_step
    assert not (run_b / "evaluations.npz").exists() and not (run_b / f"{ENV_NAME}.zip").exists()
    resumed = run_train("--resume", str(run_b), "-n", "250", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    for key in ("timesteps", "successes"):
        np.testing.assert_array_equal(np.load(run_a / "evaluations.npz")[key], np.load(run_b / "evaluations.npz")[key])
    assert (run_b / f"{ENV_NAME}.zip").is_file()


def test_nan_in_the_vae_stops_the_run_with_one_line_and_keeps_the_last_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = write_tiny_conf(tmp_path)
    train_phase = Representation.train_phase

    def phase_then_nan(self: Representation, *args: object) -> dict[str, float]:
        stats = train_phase(self, *args)
        if self.n_phases == 2:  # the phase at step 300 (TINY) leaves NaN in a decoder weight
            with torch.no_grad():
                next(self.vae.decoder.parameters()).fill_(float("nan"))
        return stats

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(Representation, "train_phase", phase_then_nan)
    argv = ["-conf", str(conf), "--seed", "3", "--save-freq", "200", "--verbose", "0", "--num-threads", "1", "--device", "cpu"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: the run diverged:") and "NaN" in err
    checkpoint = read_checkpoint(tmp_path / "logs" / "td3" / f"{ENV_NAME}_1" / "checkpoints")
    assert checkpoint.meta["step"] == 200 and checkpoint.meta["n_phases"] == 1


def test_a_nan_loss_in_the_gradient_updates_stops_the_run_with_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = write_tiny_conf(tmp_path)
    train = TD3.train

    def train_then_nan(self: TD3, gradient_steps: int, batch_size: int = 100) -> None:
        train(self, gradient_steps, batch_size)
        if self.num_timesteps >= 300:
            self.logger.record("train/critic_loss", float("nan"))

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(TD3, "train", train_then_nan)
    argv = ["-conf", str(conf), "--seed", "3", "--save-freq", "200", "--verbose", "0", "--num-threads", "1", "--device", "cpu"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gave non-finite train/critic_loss" in err
    checkpoint = read_checkpoint(tmp_path / "logs" / "td3" / f"{ENV_NAME}_1" / "checkpoints")
    assert checkpoint.meta["step"] == 200


@pytest.mark.slow
def test_n_steps_equal_half_plus_resumed_half(tmp_path: Path) -> None:
    conf = write_tiny_conf(tmp_path)
    common = ["-conf", str(conf), "--seed", "5", "--save-replay-buffer", "--verbose", "0"]
    straight = run_train(*common, "-f", "straight", "-n", "800", cwd=tmp_path)
    half = run_train(*common, "-f", "halves", "-n", "400", "--save-freq", "400", cwd=tmp_path)
    assert straight.returncode == 0 and half.returncode == 0, straight.stderr + half.stderr
    run_a, run_b = (tmp_path / f / "td3" / f"{ENV_NAME}_1" for f in ("straight", "halves"))
    resumed = run_train("--resume", str(run_b), "-n", "800", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    _assert_same_runs(run_a, run_b, 800)
    assert os.path.getsize(run_b / "progress.csv") > 0


def test_sigint_while_the_callbacks_render_their_states_exits_at_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A first run of a MuJoCo env renders its goal and embedding-shift states for minutes inside learn()."""
    from sb3_drag.envs.maze import PixelMazeEnv

    conf = write_tiny_conf(tmp_path)
    render_states, sent = PixelMazeEnv.render_states, []

    def slow_render_with_sigint(self: PixelMazeEnv, states: np.ndarray) -> np.ndarray:
        if not sent:
            _sigint(sent)
        for _ in range(300):  # 30 s of rendering, in Python steps as the MuJoCo envs' loops are
            time.sleep(0.1)
        return render_states(self, states)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(PixelMazeEnv, "render_states", slow_render_with_sigint)
    status = main(["-conf", str(conf), "--seed", "5", "-n", "800", "--verbose", "0", "--num-threads", "1", "--device", "cpu"])
    assert status == 130 and time.perf_counter() - sent[0] < 10
    assert not list(tmp_path.glob("logs/td3/*/checkpoints/step_*"))
