"""Does the agent learn on an env? Issue 45's targets for a folder of pixel runs and its state oracle.

For each pixel run (a ``compare.py`` folder or any rl-zoo log folder) and each oracle run
(``state_oracle.py --out`` folders, the same goals), over the evaluations at ``--steps``:

1. coverage: mean success coverage on the fixed goals; the target is DRAG >= 0.5 x the oracle's;
2. latent success: the mean latent reward per training episode (``rollout/ep_rew_mean``) logged after
   ``--latent-after`` steps; the sparse reward fires only within the latent radius of the goal, so it
   is > 0 exactly when the agent reaches its own goals (with ``new_goal_on_success``: the goals reached
   per episode); the target is > 0. Also the largest ``diagnostics/latent_success`` (the share of goals
   reached; before 2026-12-25 it read only the goal held at an episode's end, ~0 with a new goal at each
   success);
3. far goals: coverage of the goals farther than 2δ from the start (the mean of ``--starts`` reset
   states), against the same run's first evaluation (the untrained agent's) on those goals, or, for runs
   whose first evaluation came late, the first evaluation of the ``--untrained`` run of the same method
   and seed (a short run of the same settings). Given ``--untrained``, a run with no such run has no
   untrained number (``null``, "n/a"): its own first evaluation came late too.

Also: the binomial standard error of one evaluation's coverage, sqrt(p(1-p)/K), and the share of
each run's wall time its evaluations took. Writes ``OUT/targets.md`` and ``OUT/targets.json``::

    python benchmarks/rl_targets.py --runs benchmarks/results/umaze-rl/runs \
        --oracle benchmarks/results/umaze-rl/oracle/seed0 benchmarks/results/umaze-rl/oracle/seed1 \
        --steps 50000 100000 --out benchmarks/results/umaze-rl
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import sb3_drag  # noqa: F401  (registers the envs)
from sb3_drag.zoo import results
from sb3_drag.envs import get_pixel_env
from sb3_drag.metrics import coverage_standard_error

#: the issue's bar: DRAG's coverage against the state oracle's on the same goals
ORACLE_FRACTION = 0.5


def start_and_threshold(env_id: str, n_starts: int) -> tuple[np.ndarray, float]:
    """The mean start state over ``n_starts`` seeded resets, and the env's success threshold δ."""
    env = gym.make(env_id)
    try:
        starts = [np.asarray(env.reset(seed=seed)[1]["state"], np.float64) for seed in range(n_starts)]
        return np.mean(starts, axis=0), float(get_pixel_env(env).success_threshold)
    finally:
        env.close()


def at_steps(timesteps: np.ndarray, successes: np.ndarray, steps: Sequence[int], where: str) -> np.ndarray:
    """The rows of ``successes`` evaluated at ``steps`` (a ValueError naming the missing ones)."""
    index = {int(t): i for i, t in enumerate(timesteps)}
    missing = [s for s in steps if s not in index]
    if missing:
        raise ValueError(f"{where} has no evaluation at {missing} (it has {sorted(index)}); pass --steps it has")
    return successes[[index[s] for s in steps]]


def run_row(
    run: results.Run, steps: Sequence[int], far: np.ndarray, latent_after: int, untrained: results.Run | None
) -> dict[str, Any]:
    """The targets' numbers of one pixel run; the untrained agent's from ``untrained``'s first evaluation
    (``None``: no untrained agent, the untrained fields are ``None``)."""
    first = untrained.successes[0] if untrained is not None else None
    chosen = at_steps(run.timesteps, run.successes, steps, str(run.path))
    latent_steps, latent = run.logged("diagnostics/latent_success")
    late = latent[latent_steps > latent_after]
    reward_steps, rewards = run.logged("rollout/ep_rew_mean")
    late_rewards = rewards[reward_steps > latent_after]
    return {
        "method": run.method,
        "seed": run.seed,
        "coverage": float(chosen.mean()),
        "coverage_by_step": [float(c) for c in chosen.mean(axis=1)],
        "untrained": None if first is None else float(first.mean()),
        "untrained_step": None if untrained is None else int(untrained.timesteps[0]),
        "untrained_run": None if untrained is None else str(untrained.path),
        "far_coverage": float(chosen[:, far].mean()),
        "far_untrained": None if first is None else float(first[far].mean()),
        "latent_success_max": float(late.max()) if len(late) else float("nan"),
        "latent_success_mean": float(late.mean()) if len(late) else float("nan"),
        "rewards_per_episode": float(late_rewards.mean()) if len(late_rewards) else float("nan"),
        "eval_share": run.evaluation_share(len(run.timesteps) - 1),
    }


def oracle_row(folder: Path, steps: Sequence[int], far: np.ndarray, goals: np.ndarray) -> dict[str, Any]:
    """The oracle's coverage at ``steps`` from a ``state_oracle.py`` folder (a ValueError for other goals)."""
    with np.load(folder / results.EVALUATIONS_FILE) as data:
        timesteps, successes = data["timesteps"], data["successes"]
        if not np.allclose(data["goal_states"], goals):
            raise ValueError(
                f"{folder} was evaluated on other goals than the pixel runs: use their --eval-goals and --goal-seed"
            )
    summary = json.loads((folder / "results.json").read_text())
    chosen = at_steps(timesteps, successes, steps, str(folder))
    return {"seed": summary["seed"], "coverage": float(chosen.mean()), "far_coverage": float(chosen[:, far].mean())}


def _percent(share: float | None) -> str:
    return "n/a" if share is None else f"{100 * share:.1f}"


def report(rows: list[dict[str, Any]], oracle: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """The targets' table, per run and per method (mean of its seeds), with the verdicts for DRAG."""
    k, steps = meta["n_goals"], meta["steps"]
    oracle_cov = float(np.mean([o["coverage"] for o in oracle])) if oracle else float("nan")
    lines = [
        f"# Targets of issue 45 on `{meta['env']}`",
        "",
        f"Written by `python benchmarks/rl_targets.py {meta['argv']}`.",
        "",
        f"Coverage: the mean over the evaluations at {', '.join(f'{s:,}' for s in steps)} steps on the {k} fixed goals. "
        f"Far goals: the {meta['n_far']} of {k} goals farther than 2δ = {2 * meta['threshold']:.2f} from the start "
        f"({', '.join(f'{v:.2f}' for v in meta['start'])}). Untrained: the run's first evaluation{meta['untrained_note']}. One evaluation's "
        f"binomial standard error is {100 * coverage_standard_error(0.25, k):.1f} points at 25 % coverage "
        f"({100 * coverage_standard_error(0.5, k):.1f} at 50 %).",
        "",
        "| method | seed | coverage % (by step) | untrained % | far goals % | far, untrained % "
        f"| latent rewards per episode after {meta['latent_after']:,} | latent success (max, mean) | evaluation share of the run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["method"], r["seed"])):
        lines.append(
            f"| {r['method']} | {r['seed']} | {100 * r['coverage']:.1f} ({', '.join(f'{100 * c:.1f}' for c in r['coverage_by_step'])}) "
            f"| {_percent(r['untrained'])} | {100 * r['far_coverage']:.1f} | {_percent(r['far_untrained'])} "
            f"| {r['rewards_per_episode']:.2f} | {r['latent_success_max']:.3f}, {r['latent_success_mean']:.3f} "
            f"| {100 * r['eval_share']:.0f} % |"
        )
    for o in oracle:
        lines.append(f"| state oracle | {o['seed']} | {100 * o['coverage']:.1f} | | {100 * o['far_coverage']:.1f} | | | | |")
    lines += ["", "## DRAG against the targets (mean of its seeds)", ""]
    drag = [r for r in rows if r["method"] == "drag"]
    if drag and oracle:
        cov = float(np.mean([r["coverage"] for r in drag]))
        lines.append(
            f"- coverage {100 * cov:.1f} % against the oracle's {100 * oracle_cov:.1f} %: "
            f"{cov / oracle_cov:.2f}x (target >= {ORACLE_FRACTION}x): **{'met' if cov >= ORACLE_FRACTION * oracle_cov else 'missed'}**"
        )
    for r in sorted(drag, key=lambda r: r["seed"]):
        far_verdict = (
            "no untrained agent: not judged"
            if r["far_untrained"] is None
            else f"against {100 * r['far_untrained']:.1f} % untrained (**{'met' if r['far_coverage'] > r['far_untrained'] else 'missed'}**)"
        )
        lines.append(
            f"- seed {r['seed']}: {r['rewards_per_episode']:.2f} latent rewards per episode after {meta['latent_after']:,} steps "
            f"(latent success, target > 0: **{'met' if r['rewards_per_episode'] > 0 else 'missed'}**); far goals "
            f"{100 * r['far_coverage']:.1f} % {far_verdict}"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="folders holding the pixel runs")
    parser.add_argument("--oracle", nargs="*", type=Path, default=[], help="state_oracle.py --out folders")
    parser.add_argument("--steps", nargs="+", type=int, required=True, help="the evaluations the endpoint averages")
    parser.add_argument("--latent-after", type=int, default=50_000, help="latent success counted after this step")
    parser.add_argument(
        "--untrained",
        nargs="*",
        type=Path,
        default=[],
        help="folders of short runs: the untrained agent of the same method and seed",
    )
    parser.add_argument("--starts", type=int, default=16, help="resets whose mean state is the start")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    runs = results.find_runs(args.runs)
    envs = {run.env_id for run in runs}
    if len(envs) != 1:
        parser.error(f"the runs must share one env, got {sorted(envs)}")
    env_id = envs.pop()
    goals = runs[0].goal_states
    for run in runs:
        if not np.array_equal(run.goal_states, goals):
            parser.error(f"{run.path} was evaluated on other goals than {runs[0].path}: compare runs on the same goals")
    untrained = {(run.method, run.seed): run for run in (results.find_runs(args.untrained) if args.untrained else [])}
    for run in untrained.values():
        if run.env_id != env_id or not np.array_equal(run.goal_states, goals):
            parser.error(f"{run.path} is not on the runs' env and goals: give --untrained runs of the same settings")
    start, threshold = start_and_threshold(env_id, args.starts)
    far = np.linalg.norm(goals - start, axis=1) > 2 * threshold
    # the untrained agent: the --untrained run of the same method and seed, or, with none given, the run itself
    first_of = untrained or {(run.method, run.seed): run for run in runs}
    rows = [run_row(run, args.steps, far, args.latent_after, first_of.get((run.method, run.seed))) for run in runs]
    oracle = [oracle_row(folder, args.steps, far, goals) for folder in args.oracle]
    meta = {
        "env": env_id,
        "steps": args.steps,
        "n_goals": len(goals),
        "n_far": int(far.sum()),
        "start": [float(v) for v in start],
        "threshold": threshold,
        "latent_after": args.latent_after,
        "untrained_note": " (here the `--untrained` run of the same method and seed; n/a: none given)" if untrained else "",
        "argv": " ".join(str(a) for a in (argv if argv is not None else sys.argv[1:])),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "targets.json").write_text(json.dumps({"meta": meta, "runs": rows, "oracle": oracle}, indent=1) + "\n")
    (args.out / "targets.md").write_text(report(rows, oracle, meta))
    print((args.out / "targets.md").read_text())


if __name__ == "__main__":
    main()
