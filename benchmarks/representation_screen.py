"""Screen the representation's levers with the check (``python -m sb3_drag.check``): R² after 6 phases.

Each cell is one env, one lever (a set of ``-params`` overrides on top of ``zoo_configs/<algo>.yml``)
and one seed: a fresh representation trains ``--phases`` phases on frames of uniform valid states
and the acting latents of held-out states are read out (:func:`sb3_drag.readout.read_phases`).
Cells are appended to ``OUT/cells.jsonl`` as they finish, and a re-run skips the finished ones;
``OUT/report.md`` is the table per env and lever. The plan of the committed screen is
``benchmarks/results/representation-screen/PLAN.md``.

    python benchmarks/representation_screen.py --stage levers --out benchmarks/results/representation-screen
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import sb3_drag  # noqa: F401  (registers the ids)
from sb3_drag.zoo.check import experiment_config, frames_and_states, make_env
from sb3_drag.readout import SEES_R2, first_phase_at, likelihood_gain, read_phases

ARM, UMAZE = "sb3_drag/PixelReachHardWalls-v0", "sb3_drag/PixelPointMaze-UMaze-v0"
MAZES = [f"sb3_drag/PixelMaze{i}-v0" for i in range(1, 5)]
POINT_MAZES = [UMAZE, "sb3_drag/PixelPointMaze-Medium-v0", "sb3_drag/PixelPointMaze-Large-v0"]
#: lever name -> overrides, common to the arm and the UMaze (the plan's stage 1)
COMMON_LEVERS: dict[str, dict[str, Any]] = {
    "baseline": {},
    "gaussian": {"representation.likelihood": "gaussian", "representation.gaussian_std": 0.1},
    "gaussian_learned": {"representation.likelihood": "gaussian_learned"},
    "beta_0.1": {"representation.beta": 0.1},
    "image_64": {"representation.image_size": 64},
    "latent_4": {"representation.latent_dim": 4},
    "epochs_20": {"representation.n_epochs": 20},
}
#: the env's own rendering levers
ENV_LEVERS: dict[str, dict[str, dict[str, Any]]] = {
    ARM: {"camera_workspace": {"env_kwargs.camera": "workspace"}},
    UMAZE: {
        "ball_2": {"env_kwargs.ball_scale": 2.0},
        "ball_2_white": {"env_kwargs.ball_scale": 2.0, "env_kwargs.ball_rgba": [1.0, 1.0, 1.0, 1.0]},
    },
}


def lever_cells() -> list[tuple[str, str, dict[str, Any]]]:
    """Stage 1: every lever alone on the arm and the UMaze."""
    return [(env, name, o) for env in (ARM, UMAZE) for name, o in {**COMMON_LEVERS, **ENV_LEVERS[env]}.items()]


def baseline_cells() -> list[tuple[str, str, dict[str, Any]]]:
    """The defaults of the envs stage 1 does not screen."""
    return [(env, "baseline", {}) for env in [*MAZES, *POINT_MAZES[1:]]]


def run_cell(env_id: str, overrides: dict[str, Any], seed: int, phases: int, algo: str, method: str) -> dict[str, Any]:
    """One check: the readout after each phase, the likelihood's gain and the time."""
    config = experiment_config(env_id, algo, method, overrides)
    env = make_env(env_id, config)
    pool, pool_states, frames, states = frames_and_states(env, 1000, 500, seed)
    env.close()
    rep = config.representation
    _, rows = read_phases(rep, pool, pool_states, frames, states, phases, seed)
    return {
        "gain": likelihood_gain(pool, rep.likelihood, rep.gaussian_std),
        "r2_knn": [r.r2_knn for r in rows],
        "r2_linear": [r.r2_linear for r in rows],
        "kl": [r.kl for r in rows],
        "ess": [r.ess for r in rows],
        "weight_max": [r.weight_max for r in rows],
        "phase_time": float(np.mean([r.phase_time for r in rows])),
    }


def report(cells: list[dict[str, Any]]) -> str:
    """The table per env and lever: R² 10-NN after the last phase (each seed, mean), phase at 0.9, KL, phase time."""
    lines = [
        "| env | lever | method | R² 10-NN last phase (seeds) | mean | R² linear mean | first phase ≥ 0.9 (seeds) | KL last (nats) | s a phase |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for cell in cells:
        groups.setdefault((cell["env"], cell["lever"], cell["method"]), []).append(cell)
    for (env, lever, method), group in groups.items():
        group.sort(key=lambda c: c["seed"])
        last = [c["r2_knn"][-1] for c in group]
        reached = [str(first_phase_at(c["r2_knn"], SEES_R2) or "–") for c in group]
        lines.append(
            f"| `{env.removeprefix('sb3_drag/')}` | {lever} | {method} | {', '.join(f'{v:.2f}' for v in last)} | {np.mean(last):.2f} "
            f"| {np.mean([c['r2_linear'][-1] for c in group]):.2f} | {', '.join(reached)} "
            f"| {np.mean([c['kl'][-1] for c in group]):.2f} | {np.mean([c['phase_time'] for c in group]):.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--stage", choices=["levers", "baselines", "cells", "report"], default="levers", help="report: only OUT/report.md"
    )
    parser.add_argument("--cell", nargs="+", default=[], help="with --stage cells: ENV LEVER key:value ...")
    parser.add_argument("--envs", nargs="+", help="only these envs of the stage")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--phases", type=int, default=6)
    parser.add_argument("--algo", default="td3")
    parser.add_argument("--method", default="rig")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.stage == "report":
        cells = []
    elif args.stage == "cells":
        from sb3_drag.zoo.yml import parse_key_values

        cells = [(args.cell[0], args.cell[1], parse_key_values(args.cell[2:], "--cell"))]
    else:
        cells = lever_cells() if args.stage == "levers" else baseline_cells()
    cells = [c for c in cells if args.envs is None or c[0] in args.envs]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "cells.jsonl"
    done = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    finished = {(c["env"], c["lever"], c["seed"], c["method"]) for c in done}
    for seed in args.seeds:
        for env, lever, overrides in cells:
            if (env, lever, seed, args.method) in finished:
                continue
            result = run_cell(env, overrides, seed, args.phases, args.algo, args.method)
            record = {"env": env, "lever": lever, "overrides": overrides, "seed": seed, "method": args.method, **result}
            with path.open("a") as f:
                f.write(json.dumps(record) + "\n")
            print(
                f"{env} {lever} seed {seed}: R² {result['r2_knn'][-1]:.2f} ({result['phase_time']:.0f} s a phase)", flush=True
            )
    all_cells = [json.loads(line) for line in path.read_text().splitlines()]
    (args.out / "report.md").write_text(report(all_cells))


if __name__ == "__main__":
    main()
