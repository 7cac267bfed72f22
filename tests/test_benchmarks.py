"""The benchmark scripts: the comparison records the commands a user would type; the imagination benchmark measures what it claims."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def load_compare():
    spec = importlib.util.spec_from_file_location("compare", REPO / "benchmarks" / "compare.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["compare"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def test_recorded_train_commands_are_relative_to_the_repository() -> None:
    compare = load_compare()
    _, preset = compare.parse_args([])
    task = compare.Task(method="drag", env="sb3_drag/PixelMaze1-v0", seed=0)
    command = compare.train_command(preset, task, REPO / "benchmarks" / "results" / "x", 1)
    assert command[0] == sys.executable  # what runs
    shown = compare.shown(command)  # what the report and timings.json record
    assert shown.startswith("python train.py --algo td3 --method drag") and str(REPO) not in shown
    assert "-f benchmarks/results/x/runs/drag" in shown
    assert compare.shown([sys.executable, "/elsewhere/train.py"]) == "python /elsewhere/train.py"


def fake_run_folder(out: Path, task, run_id: int, last_step: int, checkpoint: bool = False) -> Path:
    """What train.py leaves for a task: ``out/runs/<method>/td3/<EnvName>_<id>/`` with evaluations and args."""
    folder = out / "runs" / task.method / "td3" / f"{task.env.replace('/', '-')}_{run_id}"
    (folder / task.env.replace("/", "-")).mkdir(parents=True)
    np.savez(
        folder / "evaluations.npz", timesteps=np.array([last_step]), successes=np.zeros((1, 2)), goal_states=np.zeros((2, 2))
    )
    (folder / task.env.replace("/", "-") / "args.yml").write_text(
        f"method: {task.method}\nenv: {task.env}\nseed: {task.seed}\n"
    )
    if checkpoint:
        (folder / "checkpoints" / f"step_{last_step}").mkdir(parents=True)
        (folder / "checkpoints" / "latest.yml").write_text(f"step: {last_step}\n")
    return folder


def test_a_comparison_runs_only_what_did_not_finish_and_resumes_what_was_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import json
    import subprocess

    compare = load_compare()
    _, preset = compare.parse_args(["--preset", "table7", "--methods", "rig", "drag", "--seeds", "0"])
    assert preset.steps == 200_000 and preset.envs == ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0")
    done, failed, stopped, new = [compare.Task(m, e, 0) for e in preset.envs for m in preset.methods]
    fake_run_folder(tmp_path, done, 1, preset.steps)
    failed_dir = fake_run_folder(tmp_path, failed, 1, 10_000)
    stopped_dir = fake_run_folder(tmp_path, stopped, 2, 150_000, checkpoint=True)  # SIGTERM: a checkpoint and exit 0
    timings = {
        t.name: {"returncode": rc, "wall_s": 60.0, "command": "first"} for t, rc in [(done, 0), (failed, 1), (stopped, 0)]
    }
    (tmp_path / "timings.json").write_text(json.dumps(timings))
    ran = []
    monkeypatch.setattr(
        compare.subprocess, "run", lambda command, **_: ran.append(command) or subprocess.CompletedProcess(command, 0)
    )
    timings = compare.run_tasks(preset, [done, failed, stopped, new], tmp_path, jobs=1)

    resumed = [c for c in ran if "--resume" in c]
    fresh = sorted(c[c.index("--method") + 1] + c[c.index("--env") + 1] for c in ran if "--resume" not in c)
    assert fresh == sorted(t.method + t.env for t in (failed, new))  # the finished run is not run again
    assert len(resumed) == 1 and resumed[0][resumed[0].index("--resume") + 1] == str(stopped_dir)
    assert resumed[0][resumed[0].index("-n") + 1] == str(preset.steps)
    assert stopped_dir.is_dir() and timings[stopped.name]["command"] == "first"
    assert timings[stopped.name]["wall_s"] > 60.0 and timings[new.name]["wall_s"] < 60.0  # the stopped try's time is kept
    assert (
        timings[done.name] == {"returncode": 0, "wall_s": 60.0, "command": "first"} and timings[failed.name]["returncode"] == 0
    )
    assert json.loads((tmp_path / "timings.json").read_text()) == timings
    assert not failed_dir.exists() and len(list((tmp_path / "failed").rglob("evaluations.npz"))) == 1  # set aside, not read


def test_a_comparison_sets_every_earlier_try_aside_before_the_first_run_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With ``--jobs 2`` a run folder moved aside while another thread read the folders' args.yml crashed that thread."""
    import subprocess

    compare = load_compare()
    _, preset = compare.parse_args(["--preset", "table7", "--methods", "skewfit", "--seeds", "4"])
    tasks = [compare.Task("skewfit", env, 4) for env in preset.envs]
    earlier = [fake_run_folder(tmp_path, task, 5, 90_000) for task in tasks]  # killed without a checkpoint
    left_when_started = []

    def fake_train(command: list[str], **_) -> subprocess.CompletedProcess:
        left_when_started.append(sorted(folder.name for folder in earlier if folder.exists()))
        task = next(t for t in tasks if t.env == command[command.index("--env") + 1])
        fake_run_folder(tmp_path, task, 6, preset.steps)  # what train.py makes while the other run goes on
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(compare.subprocess, "run", fake_train)
    timings = compare.run_tasks(preset, tasks, tmp_path, jobs=1)  # one at a time: the order is fixed
    assert left_when_started == [[], []]
    assert sorted(timings) == sorted(task.name for task in tasks)
    assert len(list((tmp_path / "failed").rglob("evaluations.npz"))) == 2


def test_a_stopped_comparison_starts_no_other_run_and_keeps_the_stopped_runs_time(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGTERM (or Ctrl-C) reaches the running train.py, which checkpoint and exit 0; the queue must not start."""
    import json
    import os
    import signal
    import subprocess
    import time

    compare = load_compare()
    _, preset = compare.parse_args(["--preset", "table7", "--methods", "rig", "drag", "--seeds", "5"])
    tasks = [compare.Task(m, e, 5) for e in preset.envs for m in preset.methods]
    ran = []

    def fake_train(command: list[str], **_) -> subprocess.CompletedProcess:
        ran.append(command)
        time.sleep(0.2)  # a run is under way (and compare.py waits on it) when the signal comes
        os.kill(os.getpid(), signal.SIGTERM)  # kill -- -PGID: compare.py and its train.py get it
        time.sleep(0.3)  # train.py writes its checkpoint
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(compare.subprocess, "run", fake_train)
    handler = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit, match=r"stopped by a signal: 4 runs not finished; the same command runs or resumes them"):
        compare.run_tasks(preset, tasks, tmp_path, jobs=1)
    assert len(ran) == 1
    timings = json.loads((tmp_path / "timings.json").read_text())
    assert list(timings) == [tasks[0].name] and timings[tasks[0].name]["wall_s"] >= 0.5
    assert signal.getsignal(signal.SIGTERM) == handler  # put back once the runs are over


def test_a_subset_into_a_comparison_folder_keeps_the_whole_comparison(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json
    import subprocess

    compare = load_compare()
    ran = []
    monkeypatch.setattr(
        compare.subprocess, "run", lambda command, **_: ran.append(command) or subprocess.CompletedProcess(command, 1)
    )
    out = tmp_path / "cmp"
    subset = [
        "--preset",
        "table7",
        "--out",
        str(out),
        "--methods",
        "skewfit",
        "--seeds",
        "2",
        "--envs",
        "sb3_drag/PixelMaze3-v0",
    ]
    with pytest.raises(
        SystemExit, match=r"holds no run folder yet \(runs/\): no train.py run got far enough; their output is in .*logs"
    ):
        compare.main(subset)  # the fake train.py fails and leaves no run folder
    assert (out / "command.txt").read_text() == (
        f"python benchmarks/compare.py --preset table7 --out {out} --methods skewfit --seeds 2 --envs sb3_drag/PixelMaze3-v0\n"
    )
    with pytest.raises(SystemExit):
        compare.main(["--preset", "table7", "--methods", "drag", "rig", "--seeds", "0", "1", "--out", str(out), "--jobs", "1"])
    assert len(ran) == 1 + 8  # each command runs only its own subset
    folder = compare.load_preset(out)  # the union, in the paper's method order
    assert folder.methods == ("rig", "skewfit", "drag") and folder.seeds == (0, 1, 2)
    assert folder.envs == ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0")
    assert (
        out / "command.txt"
    ).read_text() == f"python benchmarks/compare.py --preset table7 --out {out}\n"  # the whole preset

    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    with pytest.raises(SystemExit, match=r"holds a comparison with steps=200000, not 600; give another --out"):
        compare.main(["--preset", "table7", "--out", str(out), "--steps", "600"])
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before and len(
        ran
    ) == 9  # nothing run or rewritten
    assert json.loads((out / "preset.json").read_text())["steps"] == 200_000


def test_the_report_regenerates_from_the_small_result_files(tmp_path: Path) -> None:
    import json

    import yaml
    from test_plots import ENV_ID, TINY_CONFIG

    from sb3_drag import metrics
    from sb3_drag.zoo.cli import main as train_main

    compare = load_compare()
    out, conf = tmp_path / "cmp", tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY_CONFIG))
    timings = {}
    for method in ("rig", "drag"):
        for seed in (0, 1):
            argv = [
                "--algo",
                "td3",
                "--method",
                method,
                "--env",
                ENV_ID,
                "--seed",
                str(seed),
                "-f",
                str(out / "runs" / method),
            ]
            assert train_main([*argv, "-conf", str(conf), "--device", "cpu", "--verbose", "0"]) == 0
            timings[compare.Task(method, ENV_ID, seed).name] = {
                "wall_s": 60.0,
                "returncode": 0,
                "command": "python train.py ...",
            }
    for big in [*out.rglob("*.pt"), *out.rglob("*.zip")]:  # what a result folder does not commit
        big.unlink()
    _, preset = compare.parse_args(["--methods", "rig", "drag", "--steps", "300"])
    (out / "preset.json").write_text(json.dumps(compare.asdict(preset)))
    (out / "command.txt").write_text("python benchmarks/compare.py --methods rig drag --steps 300\n")
    (out / "timings.json").write_text(json.dumps(timings))
    (stopped,) = [r for r in compare.results.find_runs([out / "runs"]) if (r.method, r.seed) == ("drag", 1)]
    with np.load(stopped.path / "evaluations.npz") as saved:  # as if it were still running: its last evaluation to come
        n = len(saved["timesteps"])  # the per-evaluation arrays lose their last row; the goals and the run's names stay
        cut = {k: saved[k][: n - 1] if saved[k].ndim and len(saved[k]) == n else saved[k] for k in saved.files}
        np.savez(stopped.path / "evaluations.npz", **cut)
    compare.main(["--report-only", "--out", str(out)])

    report = (out / "report.md").read_text()
    rows = json.loads((out / "results.json").read_text())
    assert len(rows) == 4 and f"stopped before 300 steps: {compare.Task('drag', ENV_ID, 1).name}" in report
    runs = compare.finished_runs(out, 300)
    assert sorted((r.method, r.seed) for r in runs) == [("drag", 0), ("rig", 0), ("rig", 1)]
    for row in (r for r in rows if r["final_step"] >= 300):  # trustworthiness is the last evaluation's, from progress.csv
        (run,) = [r for r in runs if (r.method, r.seed) == (row["method"], row["seed"])]
        assert row["trustworthiness_states"] == run.logged("eval/trustworthiness_states")[1][-1]
        assert row["coverage_30min"] == run.final_coverage  # the tiny runs end within seconds
    ((_, scores),) = compare.plots.final_scores(runs).items()
    poi = metrics.task_probability_of_improvement([scores["drag"]], [scores["rig"]])
    assert f"| DRAG > RIG | {poi.point:.2f} [{poi.low:.2f}, {poi.high:.2f}] |" in report
    assert "| 1 V100-h, paper | 26 | 34 |" in report and "| 30 min, this machine |" in report
    assert "![coverage_vs_time](plots/coverage_vs_time.png)" in report


def load_benchmark(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


def maze(image_size: int = 48):
    import gymnasium as gym

    import sb3_drag  # noqa: F401

    return gym.make("sb3_drag/PixelMaze1-v0", image_size=image_size).unwrapped


def test_imagination_reads_the_agent_position_off_a_frame() -> None:
    imagination, env = load_benchmark("imagination"), maze()
    states = env.sample_valid_states(500, seed=3)
    frames = env.render_states(states)
    found, shows_agent = imagination.locate_agent(frames, env.canvas)
    assert shows_agent.all() and np.abs(found - states).max() < 0.2  # 2 px at 48 px
    assert (env.geometry.cell_index_of(found) == env.cell_index_of(states)).mean() > 0.95
    blank = np.full_like(frames[:2], 255)
    blank[1, ..., 1:] = 200  # a pale pink, not the agent's red
    assert not imagination.locate_agent(blank, env.canvas)[1].any()


def test_imagination_skews_and_measures() -> None:
    imagination, env = load_benchmark("imagination"), maze()
    job = imagination.Job("rig", 0, "sb3_drag/PixelMaze1-v0", "bfs", 1, 100, 1.0, 0.01, 10)
    states = imagination.skewed_states(env, job, np.random.default_rng(0))
    share = np.bincount(env.cell_index_of(states), minlength=25) / len(states)
    distance = env.cell_distance_from_start
    assert share[distance == 0].sum() > share[distance == 1].sum() / 2 > share[distance >= 3].sum()
    rollouts = imagination.skewed_states(
        env, imagination.Job(**{**job.__dict__, "skew": "rollouts", "episodes": 4}), np.random.default_rng(0)
    )
    assert (
        len(rollouts) == 4 * env.horizon
        and (env.cell_index_of(rollouts[:: env.horizon]) == env.cell_index_of(env.geometry.start_cell[None])[0]).all()
    )
    assert imagination.cell_entropy(np.arange(25), 25) == pytest.approx(np.log(25))
    assert imagination.cell_entropy(np.zeros(7, int), 25) == 0.0
    assert imagination.parse_variant("drag:lam=30,weighter_lr=1e-4") == ("drag", {"lam": 30.0, "weighter_lr": 1e-4})
    assert imagination.parse_variant("rig:standardize_latents=False") == ("rig", {"standardize_latents": False})
    assert imagination.sweep_key(["drag:lam=3", "drag:lam=30"]) == "lam"
    assert imagination.sweep_key(["rig", "drag"]) is None
    with pytest.raises(SystemExit, match="expected key=value"):
        imagination.parse_variant("drag:lam")
    assert imagination.representation_config("sb3_drag/PixelMaze1-v0", "skewfit:alpha=-0.1").alpha == -0.1
    for variant, match in [
        ("drag:lamb=3", "unexpected keyword argument 'lamb'"),
        ("drag:lam=x", "neither a number nor true/false"),
        ("drag:lam=-1", "must be > 0"),
    ]:
        with pytest.raises(SystemExit, match=match):
            imagination.representation_config("sb3_drag/PixelMaze1-v0", variant)


def test_imagination_report_gives_each_seed() -> None:
    imagination = load_benchmark("imagination")
    metrics = {key: 0.5 for key in imagination.METRICS}
    common = dict(rare_cells=17, pool_share=[0.5, 0.5], rare=0.01, rare_area=0.68, seconds=1.0)
    results = [
        {**common, **metrics, "variant": v, "seed": seed, "rare_share_decoder": value}
        for v, seed, value in [("drag", 1, 0.133), ("drag", 0, 0.06), ("rig", 0, 0.017)]
    ]
    table = imagination.summarise(results, ["rig", "drag"])
    assert "| drag | 2 | " in table and "0.097 [" in table  # mean of 0.06 and 0.133
    assert "| drag | 0.060 / 0.133 | 0.500 / 0.500 |" in table and "| rig | 0.017 / - |" in table


def test_imagination_reads_one_trained_vae_in_several_refits() -> None:
    imagination = load_benchmark("imagination")
    readouts = ("standardize_latents=false", "standardize_weighted=true,min_latent_spread=0")
    job = imagination.Job("drag", 0, "sb3_drag/PixelMaze1-v0", "bfs", 1, 4, 2.0, 0.01, 20, readouts)
    off, floor = imagination.run_job(job)
    assert (off["variant"], floor["variant"]) == (
        "drag@standardize_latents=false",
        "drag@standardize_weighted=true,min_latent_spread=0",
    )
    for key in ("ess", "recon", "vae_spread", "pool_share"):  # one training, two read-outs
        assert off[key] == floor[key]
    # a floor of 0 never rescales: only the weighted centring separates the two read-outs
    assert off["by_encoder"] != floor["by_encoder"] or off["by_decoder"] != floor["by_decoder"]
    with pytest.raises(SystemExit, match="readout 'lamb=1'"):
        imagination.main(["--variants", "rig", "--readouts", "lamb=1", "--out", "/nonexistent"])


#: seeds of the mechanism test (``benchmarks/imagination.py``'s defaults: 20.5 min in one process beside another)
MECHANISM_SEEDS = (0, 1, 2)
#: DRAG's decoded prior puts at least this much more of its mass on rare cells than RIG's, per seed
#: (measured: 0.043-0.081, benchmarks/results/imagination/maze1)
MECHANISM_MARGIN = 0.02


def decoded_rare_shares(imagination, variant: str, **sizes: float) -> np.ndarray:
    jobs = [imagination.Job(variant, seed, "sb3_drag/PixelMaze1-v0", "rollouts", **sizes) for seed in MECHANISM_SEEDS]
    return np.array([imagination.run_job(job)[0]["rare_share_decoder"] for job in jobs])


@pytest.mark.slow
def test_drags_imagined_goals_reach_the_rare_cells_that_rigs_squeeze_out(monkeypatch: pytest.MonkeyPatch) -> None:
    """Paper §3: on the same skewed pool, DRAG's decoded prior samples land in rarely seen cells
    more often than RIG's, in every seed; with DRAG's weights forced to 1 the margin is gone."""
    import torch

    from sb3_drag import Representation

    imagination = load_benchmark("imagination")
    sizes = dict(phases=10, episodes=200, tau=2.0, rare=0.01, prior_samples=1000)  # the benchmark's defaults
    rig = decoded_rare_shares(imagination, "rig", **sizes)
    drag = decoded_rare_shares(imagination, "drag", **sizes)
    assert (drag - rig).min() > MECHANISM_MARGIN, (rig, drag)
    monkeypatch.setattr(Representation, "_minibatch_weights", lambda self, x, generator: torch.ones(x.shape[0]))
    unweighted = decoded_rare_shares(imagination, "drag", **sizes)
    assert not (unweighted - rig).min() > MECHANISM_MARGIN, (rig, unweighted)


def test_the_state_oracle_sees_true_states_and_measures_coverage_as_the_paper(tmp_path: Path) -> None:
    import json

    oracle = load_benchmark("state_oracle")
    env = oracle.StateGoalEnv(gym_make("sb3_drag/PixelMaze1-v0"))
    goal = env.base.sample_valid_states(1, seed=4)[0]
    obs, info = env.reset(seed=0, options={"goal": goal})
    np.testing.assert_allclose(obs["observation"], info["state"], atol=1e-6)
    np.testing.assert_allclose(obs["desired_goal"], goal, atol=1e-6)
    for t in range(1, env.base.horizon + 1):  # truncated at T by the wrapper itself (step_state bypasses TimeLimit)
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert reward == env.compute_reward(obs["achieved_goal"], goal, info) == (0.0 if info["is_success"] else -1.0)
        assert terminated == info["is_success"] and truncated == (t == env.base.horizon)
    # a real TD3 trained for a few hundred updates, then the paper's coverage on 10 fixed goals
    out = tmp_path / "oracle"
    oracle.main(
        [
            "--env",
            "sb3_drag/PixelMaze1-v0",
            "--steps",
            "3000",
            "--eval-freq",
            "3000",
            "--eval-goals",
            "10",
            "--eval-envs",
            "4",
            "--out",
            str(out),
        ]
    )
    results = json.loads((out / "results.json").read_text())
    assert results["timesteps"] == [3000] and 0.0 <= results["coverage"][0] <= 1.0
    assert len(results["first_action_size"]) == 1 and 0.0 <= results["first_action_size"][0] <= 1.0
    with np.load(out / "evaluations.npz") as data:
        reached, lengths = data["successes"][0].astype(bool), data["ep_lengths"][0]
        assert data["goal_states"].shape == (10, 2) and results["coverage"][0] == reached.mean()
    assert np.all(lengths[~reached] == 50) and np.all((lengths[reached] >= 1) & (lengths[reached] <= 50))
    assert (out / "command.txt").read_text().startswith("python benchmarks/state_oracle.py --env sb3_drag/PixelMaze1-v0")


def test_the_state_oracle_can_train_as_the_pixel_runs_do_a_new_goal_at_each_success_and_its_own_radius() -> None:
    oracle = load_benchmark("state_oracle")
    env = oracle.StateGoalEnv(gym_make("sb3_drag/PixelMaze1-v0"), on_success="new-goal", threshold=100.0)
    obs, _ = env.reset(seed=0)
    goals = [obs["desired_goal"]]
    for _ in range(5):  # every step succeeds at a radius of 100: a new goal each step, the episode goes on
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert reward == 0.0 and not terminated and not truncated
        assert info["is_success"] == (np.linalg.norm(info["state"] - goals[-1]) < env.base.success_threshold)
        assert not np.allclose(obs["desired_goal"], goals[-1])
        goals.append(obs["desired_goal"])
    tight = oracle.StateGoalEnv(gym_make("sb3_drag/PixelMaze1-v0"), threshold=0.01)
    start = tight.reset(seed=1)[1]["state"]
    tight.reset(seed=1, options={"goal": start + 0.05})  # within δ = 0.15, not within 0.01
    _, reward, terminated, _, info = tight.step(np.zeros(2, np.float32))
    assert info["is_success"] and reward == -1.0 and not terminated  # the coverage's δ, the training reward's own radius
    with pytest.raises(ValueError, match="on_success must be one of"):
        oracle.StateGoalEnv(gym_make("sb3_drag/PixelMaze1-v0"), on_success="stop")


def test_state_oracle_coverage_ends_each_episode_at_its_first_success() -> None:
    oracle = load_benchmark("state_oracle")
    envs = [oracle.StateGoalEnv(gym_make("sb3_drag/PixelMaze1-v0")) for _ in range(2)]
    start = envs[0].reset(seed=1_000_000)[1]["state"]  # goal k starts from seed 1_000_000 + k
    far = envs[0].base.sample_valid_states(200, seed=0)
    far = far[np.linalg.norm(far - start, axis=1) > 3.0][:1]

    class StandStill:  # the policy that never moves: only a goal at the start is reached, at step 1
        def predict(self, obs, deterministic):
            assert deterministic
            return np.zeros((len(obs["observation"]), 2), np.float32), None

    goals = np.concatenate([start[None], far])
    reached, lengths = oracle.success_coverage(StandStill(), envs, goals, 1_000_000)
    assert reached[0] and lengths[0] == 1 and not reached[1] and lengths[1] == 50


def gym_make(env_id: str):
    import gymnasium as gym

    import sb3_drag  # noqa: F401

    return gym.make(env_id)


def test_eval_noise_evaluates_a_finished_run_again_and_repeats_exactly_on_one_goal_set(tmp_path: Path) -> None:
    import yaml
    from test_plots import ENV_ID, TINY_CONFIG

    from sb3_drag.zoo.cli import main as train_main

    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY_CONFIG))
    argv = ["--algo", "td3", "--method", "rig", "--env", ENV_ID, "-f", str(tmp_path / "logs"), "-conf", str(conf)]
    assert train_main([*argv, "--device", "cpu", "--verbose", "0"]) == 0
    (run_dir,) = (tmp_path / "logs" / "td3").iterdir()
    results = load_benchmark("eval_noise").main([str(run_dir), "--goal-seeds", "0", "0", "1", "--n-eval-envs", "3"])
    assert [r["goal_seed"] for r in results] == [0, 0, 1] and results[0] == {**results[1], "seconds": results[0]["seconds"]}
    with np.load(run_dir / "evaluations.npz") as data:  # the run's last evaluation, of the same policy and goals
        assert data["successes"][-1].astype(int).tolist() == results[0]["reached"]


def test_run_readout_reads_the_runs_radius_and_scores_an_exact_map_as_exact(tmp_path: Path, monkeypatch) -> None:
    """A finished run's readout: its own radius from config.yml, and a representation that encodes the state itself
    reads R² 1, latent scale 1 and a latent reward at δ that agrees with the env's success on every pair."""
    import json

    import yaml
    from test_plots import ENV_ID, TINY_CONFIG

    from sb3_drag.envs import get_pixel_env
    from sb3_drag.zoo import results
    from sb3_drag.zoo.cli import main as train_main

    delta = get_pixel_env(gym_make(ENV_ID)).success_threshold
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump(TINY_CONFIG))
    argv = ["--algo", "td3", "--method", "drag", "--env", ENV_ID, "-f", str(tmp_path / "logs"), "-conf", str(conf)]
    argv += ["--seed", "0"]  # a fixed seed: the readout below is of one known run
    assert (
        train_main([*argv, "-params", f"latent_reward.distance_threshold:{delta}", "--device", "cpu", "--verbose", "0"]) == 0
    )
    readout = load_benchmark("run_readout")
    (run,) = results.find_runs([tmp_path / "logs"])

    class StateAsLatent:  # the frames below are the states themselves
        @staticmethod
        def encode(frames: np.ndarray) -> np.ndarray:
            return np.asarray(frames, np.float32)

    monkeypatch.setattr(type(run.pixel_env), "render_states", lambda self, states: np.asarray(states))
    run._cache["representation"] = StateAsLatent()
    row = readout.run_readout(run, n_fit=400, n_held_out=200, seed=3)
    assert row["distance_threshold"] == delta and row["method"] == "drag"
    assert row["r2_linear"] == pytest.approx(1.0) and row["r2_knn"] > 0.95
    assert row["latent_scale"] == pytest.approx(1.0) and row["delta_in_latent_units"] == pytest.approx(delta)
    assert (row["reward_precision"], row["reward_recall"]) == (1.0, 1.0)
    run._cache["representation"] = type("FarApart", (), {"encode": staticmethod(lambda f: 1e6 * StateAsLatent.encode(f))})()
    apart = readout.run_readout(run, n_fit=400, n_held_out=200, seed=3)  # no pair within the radius: nothing rewarded
    assert (apart["reward_precision"], apart["reward_recall"]) == (None, 0.0)
    config_file = results.RunPaths.of_existing(run.path).config_file
    original = config_file.read_text()
    written = yaml.safe_load(original)
    written["latent_reward"].update(distance_threshold=99.0, match_success_radius=True)  # a radius that moved
    config_file.write_text(yaml.safe_dump(written))
    logged = run.logged("representation/distance_threshold")[1][-1]
    assert readout.run_readout(run, n_fit=400, n_held_out=200, seed=3)["distance_threshold"] == logged != 99.0
    config_file.write_text(original)
    monkeypatch.undo()  # the real representation, through the command line
    out = tmp_path / "readout.json"
    readout.main([str(tmp_path / "logs"), "--fit", "60", "--held-out", "40", "--out", str(out)])
    (real,) = json.loads(out.read_text())
    assert real["distance_threshold"] == delta and real["r2_linear"] <= 1.0
    # a tiny run's latents may reward no pair at all: its precision is then undefined, written as null
    assert real["reward_precision"] is None or 0.0 <= real["reward_precision"] <= 1.0


def test_arms_report_gives_each_arm_and_its_paired_difference_from_the_first(tmp_path) -> None:
    arms = load_benchmark("arms")

    def numbers(rare: float, cov: float) -> dict[str, float]:
        return {"goals/rare_share": rare, "goals/unvisited_share": 0.0, "goals/rare_success": 0.5, "coverage": cov}

    table = {
        ("sb3_drag/PixelMaze2-v0", "drag", 3): {"current": numbers(0.1, 20.0), "candidate": numbers(0.25, 18.0)},
        ("sb3_drag/PixelMaze2-v0", "rig", 3): {"current": numbers(0.2, 22.0)},  # its candidate run is missing
    }
    lines = arms.report_lines(table, ["current", "candidate"])
    assert "| env | method | seed | current | candidate | candidate − current |" in lines
    assert "| PixelMaze2-v0 | DRAG | 3 | 0.100 | 0.250 | +0.150 |" in lines
    assert "| PixelMaze2-v0 | DRAG | 3 | 20.0 | 18.0 | -2.0 |" in lines
    assert "| PixelMaze2-v0 | RIG | 3 | 0.200 | - | - |" in lines
    assert lines.index("## coverage (%)") > lines.index("## rare share")
    with pytest.raises(SystemExit, match="no runs in .*candidate/runs"):
        arms.collect(tmp_path, ["candidate"], 10_000, 2)


def test_vae_step_variants_compute_the_plain_steps_gradients(capsys: pytest.CaptureFixture[str]) -> None:
    variants = load_benchmark("vae_step_variants")
    variants.main(["--repeats", "1", "--steps", "1", "--no-compile"])
    rows = {line.split("|")[0].strip(): line.split("|") for line in capsys.readouterr().out.splitlines() if "|" in line}
    assert set(rows) == {"variant", "plain", "channels_last"}
    assert float(rows["plain"][2]) == 1.0 and float(rows["plain"][3]) == 0.0
    assert float(rows["channels_last"][3]) < 1e-3  # the same gradients to float tolerance


def test_per_env_table_reads_each_runs_coverage_and_minutes_at_the_step(tmp_path: Path) -> None:
    per_env = load_benchmark("per_env")
    from sb3_drag.zoo.results import find_runs

    compare = load_compare()
    for seed, reached, seconds in [(0, 1, 600.0), (1, 3, 1200.0)]:
        folder = fake_run_folder(tmp_path, compare.Task("drag", "sb3_drag/PixelMaze2-v0", seed), seed + 1, 200)
        successes = np.zeros((2, 4))
        successes[1, :reached] = 1  # the step-200 evaluation reached `reached` of the 4 goals
        np.savez(folder / "evaluations.npz", timesteps=np.array([100, 200]), successes=successes, goal_states=np.zeros((4, 2)))
        progress = f"time/total_timesteps,time/time_elapsed,eval/time\n100,{seconds / 2},\n100,,30\n200,{seconds},\n"
        (folder / "progress.csv").write_text(progress if seed == 0 else progress + f"200,,{seconds / 4}\n")
    lines = per_env.table(find_runs([tmp_path]), 200).splitlines()
    assert lines[0].startswith("| env | method | seeds | coverage at 200 steps (%) | training minutes to it |")
    # seed 0 did not log its second evaluation's time (an older run): the share is seed 1's, (30 + 300) / (1200 + 300)
    assert lines[2] == "| `sb3_drag/PixelMaze2-v0` | drag | 0, 1 | 50.0 (25.0-75.0) | 10-20 | 22 % |"
    assert len(per_env.table(find_runs([tmp_path]), 150).splitlines()) == 2  # no run evaluated at 150


def curve_run_folder(out: Path, task, coverages: list[float], n_goals: int = 20) -> None:
    """A finished run's small files: evaluations at 10k, 20k, ... whose coverages are ``coverages``."""
    folder = fake_run_folder(out, task, task.seed + 1, 10_000)
    successes = np.array([np.arange(n_goals) < round(c * n_goals) for c in coverages], dtype=np.float64)
    np.savez(
        folder / "evaluations.npz",
        timesteps=10_000 * np.arange(1, len(coverages) + 1),
        successes=successes,
        goal_states=np.zeros((n_goals, 2)),
    )


def table_row(report: str, section: str, row: str) -> list[str]:
    """The cells after the first of the row starting ``| row |`` in the report's section whose heading starts ``section``."""
    body = report.split(f"\n## {section}", 1)[1].split("\n## ", 1)[0]
    (line,) = [line for line in body.splitlines() if line.startswith(f"| {row} |")]
    return [cell.strip() for cell in line.strip("|").split("|")][1:]


def test_the_report_counts_every_run_where_the_seed_counts_differ(tmp_path: Path) -> None:
    import json

    compare = load_compare()
    mazes = ("sb3_drag/PixelMaze1-v0", "sb3_drag/PixelMaze3-v0")
    # DRAG's first seeds end high, its later ones low: cutting to RIG's 2 seeds would change every DRAG > RIG
    final = {
        ("rig", mazes[0]): (0.4, 0.5),
        ("drag", mazes[0]): (0.6, 0.7, 0.2, 0.25),
        ("rig", mazes[1]): (0.3, 0.35, 0.4),
        ("drag", mazes[1]): (0.45, 0.5, 0.1),
    }
    tasks = []
    for (method, env), values in final.items():
        for seed, c in enumerate(values):
            tasks.append(compare.Task(method, env, seed))
            curve_run_folder(tmp_path, tasks[-1], [0.1, 0.2, c, c, c, c, c])
    _, preset = compare.parse_args(["--methods", "rig", "drag", "--seeds", "0", "1", "2", "3", "--envs", *mazes])
    preset = compare.Preset(**{**compare.asdict(preset), "steps": 70_000})
    compare.add_to_plan(tmp_path, tasks)
    timings = {t.name: {"wall_s": 60.0, "returncode": 0, "command": "python train.py ..."} for t in tasks}
    rows = compare.collect(tmp_path, timings, preset.steps)
    report = compare.report_markdown(rows, "python benchmarks/compare.py ...", preset, timings, [], tmp_path)

    # the probability-of-improvement section gives the final endpoint's table, on all 12 runs
    assert "## Probability of improvement of DRAG on the final evaluation, all 12 runs" in report
    ours = table_row(report, "Probability of improvement of DRAG", "DRAG > RIG")
    endpoint = table_row(report, "Secondary endpoint: final evaluation", "DRAG > RIG")
    assert ours == [cell.split(" / p = ")[0] for cell in endpoint]
    # the aggregates need a full matrix: the heading says they keep the first 2 seeds, 8 of the 12 runs
    assert (
        "## rliable aggregates of final success coverage on the first 2 seeds of every env and method only, 8 of the 12 runs"
        in report
    )
    # the plan is the 12 runs asked for (not the preset's 2 x 2 x 4 product), all done
    assert "- the plan (`tasks.json`): 12 runs; 12 reached 70,000 steps, all of them" in report
    # what the runs rule out: the mean over the mazes of mean DRAG - mean RIG, in points
    gap = 100 * np.mean([np.mean(final["drag", e]) - np.mean(final["rig", e]) for e in mazes])
    assert f"all 2 envs {gap:+.2f} [" in report
    assert (
        "per 100k steps" in report
        and "p of the one-sided stratified permutation test of X > Y on the mean difference" in report
    )
    compare.add_to_plan(tmp_path, [compare.Task("rig", mazes[1], 3)])
    assert {"method": "rig", "env": mazes[1], "seed": 3} in json.loads((tmp_path / "tasks.json").read_text())
    assert compare.missing_line(rows, preset, tmp_path).endswith(
        "13 runs; 12 reached 70,000 steps; still to run (the same commands run them): rig_PixelMaze3-v0_3"
    )


def test_rl_targets_reads_coverage_far_goals_latent_success_and_the_oracle(tmp_path: Path) -> None:
    """Issue 45's three targets from a run's small files, on goals near and far from the start."""
    targets = load_benchmark("rl_targets")
    compare = load_compare()
    env_id = "sb3_drag/PixelMaze1-v0"
    start, delta = targets.start_and_threshold(env_id, 4)
    goals = np.array([start, start, start + [3 * delta, 0], start + [0, 3 * delta]])  # two near, two beyond 2δ
    folder = fake_run_folder(tmp_path, compare.Task("drag", env_id, 0), 1, 200)
    # evaluations at 50 (untrained: the near goals), 100 and 200 (near, then one far goal more)
    successes = np.array([[1, 1, 0, 0], [1, 0, 1, 0], [1, 1, 1, 1]], dtype=np.float64)
    np.savez(folder / "evaluations.npz", timesteps=np.array([50, 100, 200]), successes=successes, goal_states=goals)
    (folder / "progress.csv").write_text(
        "time/total_timesteps,time/time_elapsed,eval/time,diagnostics/latent_success,rollout/ep_rew_mean\n"
        "50,10,,0.5,2.0\n50,,5,,\n100,20,,0.0,0.0\n100,,5,,\n150,30,,0.25,0.5\n200,40,,0.0,1.5\n200,,5,,\n"
    )
    oracle = tmp_path / "oracle"
    oracle.mkdir()
    np.savez(oracle / "evaluations.npz", timesteps=np.array([100, 200]), successes=np.ones((2, 4)), goal_states=goals)
    (oracle / "results.json").write_text('{"seed": 0}')
    targets.main(
        [
            "--runs",
            str(tmp_path / "runs"),
            "--oracle",
            str(oracle),
            "--steps",
            "100",
            "200",
            "--latent-after",
            "100",
            "--starts",
            "4",
            "--out",
            str(tmp_path),
        ]
    )
    (row,), (oracle_row,) = (json.loads((tmp_path / "targets.json").read_text())[k] for k in ("runs", "oracle"))
    assert row["coverage"] == pytest.approx(6 / 8) and row["coverage_by_step"] == [0.5, 1.0]
    assert (row["untrained"], row["far_coverage"], row["far_untrained"]) == (0.5, 0.75, 0.0)
    assert row["latent_success_max"] == 0.25  # logged after step 100 only: 0.25 at 150, 0 at 200
    assert row["rewards_per_episode"] == pytest.approx(1.0)  # after step 100: 0.5 at 150, 1.5 at 200
    assert row["eval_share"] == pytest.approx(
        15 / (40 + 5)
    )  # three evaluations of 5 s over 40 s of training, the last not yet counted
    assert oracle_row["coverage"] == 1.0
    report = (tmp_path / "targets.md").read_text()
    assert "75.0 % against the oracle's 100.0 %: 0.75x (target >= 0.5x): **met**" in report
    assert "far goals 75.0 % against 0.0 % untrained (**met**)" in report
    assert "1.00 latent rewards per episode after 100 steps (latent success, target > 0: **met**)" in report
    with pytest.raises(ValueError, match=r"has no evaluation at \[150\]"):
        targets.main(["--runs", str(tmp_path / "runs"), "--steps", "150", "--out", str(tmp_path)])
    # a run whose first evaluation came late takes the untrained agent from a short run of its method and seed
    short = fake_run_folder(tmp_path / "short", compare.Task("drag", env_id, 0), 2, 5)
    np.savez(short / "evaluations.npz", timesteps=np.array([5]), successes=np.array([[1.0, 0, 1, 0]]), goal_states=goals)
    (short / "progress.csv").write_text((folder / "progress.csv").read_text())
    with_short = tmp_path / "with-short"
    targets.main(
        ["--runs", str(tmp_path / "runs"), "--untrained", str(tmp_path / "short"), "--steps", "100", "200"]
        + ["--starts", "4", "--out", str(with_short)]
    )
    (row,) = json.loads((with_short / "targets.json").read_text())["runs"]
    assert (row["untrained"], row["untrained_step"], row["far_untrained"]) == (0.5, 5, 0.5)
    assert "far goals 75.0 % against 50.0 % untrained (**met**)" in (with_short / "targets.md").read_text()
    # given --untrained, a run without one of its method and seed has no untrained number: its first evaluation came late
    rig = fake_run_folder(tmp_path / "rig", compare.Task("rig", env_id, 0), 1, 200)
    for name in ("evaluations.npz", "progress.csv"):
        (rig / name).write_bytes((folder / name).read_bytes())
    targets.main(
        ["--runs", str(tmp_path / "runs"), str(tmp_path / "rig"), "--untrained", str(tmp_path / "short")]
        + ["--steps", "100", "200", "--starts", "4", "--out", str(with_short)]
    )
    rows = {r["method"]: r for r in json.loads((with_short / "targets.json").read_text())["runs"]}
    assert rows["drag"]["untrained"] == 0.5 and (rows["rig"]["untrained"], rows["rig"]["far_untrained"]) == (None, None)
    assert "| rig | 0 | 75.0 (50.0, 100.0) | n/a | 75.0 | n/a |" in (with_short / "targets.md").read_text()
    np.savez(short / "evaluations.npz", timesteps=np.array([5]), successes=np.ones((1, 2)), goal_states=goals[:2])
    with pytest.raises(SystemExit):
        targets.main(["--runs", str(tmp_path / "runs"), "--untrained", str(tmp_path / "short"), "--steps", "100"]
                     + ["--out", str(with_short)])  # fmt: skip


def test_latent_map_counts_the_pairs_a_folded_map_rewards_across_a_wall() -> None:
    latent_map = load_benchmark("latent_map")
    states = np.array([[0.0, 0.0], [0.1, 0.0], [3.0, 0.0]])
    folded = np.array([[0.0, 0.0], [0.1, 0.0], [0.05, 0.05]])  # the far state put beside the near ones
    pairs = latent_map.false_pairs(folded, states, radius=0.2, delta=0.45)
    assert (pairs["rewarded_pairs"], pairs["false_pairs"]) == (6, 4)  # every ordered pair; 4 of them 2.9-3.0 apart
    assert pairs["false_median_state_distance"] == pytest.approx(2.95) and pairs["false_beyond_two_delta"] == 1.0
    faithful = latent_map.false_pairs(states, states, radius=0.2, delta=0.45)
    assert (faithful["rewarded_pairs"], faithful["false_pairs"]) == (2, 0)
