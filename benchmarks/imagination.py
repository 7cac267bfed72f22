"""The paper's mechanism without RL: where each method's prior N(0, I) lands after training on skewed frames.

Paper: Castanet et al. 2025 (DRAG), §3 and Fig. 1. Trained on the frames of an exploring agent's
buffer, which over-represent the start, RIG's β-VAE gives the rarely visited states a sliver of the
latent space, so goals drawn from the prior land near the start. DRAG's weighter up-weights the
frames the VAE models worst (Eq. 5), so the prior keeps covering the frontier. Skew-Fit weights by
p_θ(x)^α; ``skewfit_clipped`` caps those weights at 5 (``sb3_drag/representation/clipped_skewfit.py``).

Each job trains one method's :class:`~sb3_drag.Representation` (the settings of
``zoo_configs/td3.yml`` for that method, plus the variant's overrides) for ``--phases`` phases
with the public ``train_phase`` on a fixed pool of frames whose states follow a skewed distribution:

- ``rollouts``: the states of ``--episodes`` random-action episodes from the start (T = 50), like
  the warm-up part of an agent's buffer;
- ``bfs``: a cell drawn with probability ∝ exp(−d / τ), d its BFS distance from the start cell,
  then a point uniform in it.

Then it draws ``--prior-samples`` goals z ~ N(0, I) in the agent's latent coordinates and reads
where they land on the maze in two ways: through the encoder (the valid state whose encoding is
nearest) and through the decoder (the valid state whose frame is nearest to the decoded image).
Per job it reports the prior's share in the rare cells (those holding < ``--rare`` of the pool)
and in the far cells (maze distance from the start above the median cell's; 12 of 25 cells), the entropy of its distribution over cells, the encoder's trustworthiness (k = 5) on uniform
valid states, and the mean effective sample size of the phases' weights. Seeds are aggregated
with 95 % t-intervals. Variants name a method and overrides: ``drag``, ``drag:lam=30``,
``skewfit:alpha=-0.1``.

    python benchmarks/imagination.py                                   # 4 methods x 3 seeds, PixelMaze1
    python benchmarks/imagination.py --env sb3_drag/PixelMaze3-v0 --out benchmarks/results/imagination/maze3
    python benchmarks/imagination.py --variants drag:lam=3 drag:lam=10 drag:lam=30 drag:lam=100 drag:lam=300 \\
        --out benchmarks/results/imagination/lam
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
import torch
from scipy import stats

import sb3_drag  # noqa: F401  (registers the envs)
from sb3_drag import Representation, RepresentationConfig
from sb3_drag.zoo.config import default_conf_file, load_experiment_config
from sb3_drag.envs.maze import MazeCanvas, PixelMazeEnv
from sb3_drag.zoo.frontier import nearest_index
from sb3_drag.metrics import trustworthiness

REPO = Path(__file__).resolve().parents[1]
#: valid states that stand for the whole maze when prior samples are read back
N_REFERENCE = 4000
#: seed of those reference states (the same for every job)
REFERENCE_SEED = 12345
#: the metrics of one job, in table order
METRICS = (
    "rare_share_encoder",
    "rare_share_decoder",
    "far_share_decoder",
    "entropy_encoder",
    "entropy_decoder",
    "decoded_agent",
    "trustworthiness",
    "ess",
    "vae_spread",
    "vae_weighted_spread",
)
#: the metrics the report also gives seed by seed (the issue's criteria hold per seed)
PER_SEED = ("rare_share_decoder", "far_share_decoder", "trustworthiness", "ess")
#: a decoded frame shows an agent when some pixel is at least this red (R − max(G, B), of 255)
MIN_REDNESS = 64


@dataclass(frozen=True)
class Job:
    """One representation trained on one pool and measured."""

    variant: str
    seed: int
    env_id: str
    skew: str
    phases: int
    episodes: int
    tau: float
    rare: float
    prior_samples: int
    #: refit settings the trained VAE's prior is also read in (``standardize_latents=false``): paired, no retraining
    readouts: tuple[str, ...] = ()


#: the words a variant may give a boolean setting
BOOLEANS = {"true": True, "false": False}


def parse_variant(variant: str) -> tuple[str, dict[str, Any]]:
    """``"drag:lam=30,align_latents=false"`` -> ``("drag", {"lam": 30.0, "align_latents": False})``."""
    method, _, rest = variant.partition(":")
    overrides: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"imagination.py: error: variant {variant!r}: expected key=value after ':', got {item!r}")
        if value.lower() in BOOLEANS:
            overrides[key] = BOOLEANS[value.lower()]
            continue
        try:
            overrides[key] = float(value)
        except ValueError:
            raise SystemExit(
                f"imagination.py: error: variant {variant!r}: {key}={value!r} is neither a number nor true/false"
            ) from None
    return method, overrides


def representation_config(env_id: str, variant: str) -> RepresentationConfig:
    """The representation settings train.py uses for this method (``zoo_configs/td3.yml``), with the overrides."""
    method, overrides = parse_variant(variant)
    config = load_experiment_config(default_conf_file("td3"), env_id, "td3", method).representation
    try:
        return replace(config, **overrides)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"imagination.py: error: variant {variant!r}: {e}") from None


def skewed_states(env: PixelMazeEnv, job: Job, rng: np.random.Generator) -> np.ndarray:
    """The pool's states: random-action episodes from the start, or cells weighted by exp(−BFS distance / τ)."""
    if job.skew == "rollouts":
        states = []
        for _ in range(job.episodes):
            _, info = env.reset(seed=int(rng.integers(2**31)))
            states.append(info["state"])
            for _ in range(env.horizon - 1):
                _, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, 2))
                states.append(info["state"])
        return np.array(states)
    weights = np.exp(-env.cell_distance_from_start / job.tau)
    cells = env.cells[rng.choice(len(env.cells), size=job.episodes * env.horizon, p=weights / weights.sum())]
    return env.geometry.sample_in_cells(cells, env.valid_margin, rng)


def cell_entropy(cells: np.ndarray, n_cells: int) -> float:
    """Entropy (nats) of the distribution of ``cells`` over ``n_cells`` cells; log(n_cells) is uniform."""
    if len(cells) == 0:
        return 0.0
    p = np.bincount(cells, minlength=n_cells) / len(cells)
    return float(-(p[p > 0] * np.log(p[p > 0])).sum())


def locate_agent(frames: np.ndarray, canvas: MazeCanvas) -> tuple[np.ndarray, np.ndarray]:
    """Where decoded frames show the agent: the centroid of their reddest pixels, in maze coordinates.

    Redness is R − max(G, B): 255 on the red square, 0 on the white floor and black walls.

    :param frames: uint8 (B, H, W, 3)
    :param canvas: the env's drawing
    :return: states (B, 2) and whether a frame shows an agent at all (redness ≥ ``MIN_REDNESS`` somewhere)
    """
    frames = frames.astype(np.float32)
    redness = np.clip(frames[..., 0] - frames[..., 1:].max(axis=-1), 0, None)
    peak = redness.reshape(len(frames), -1).max(axis=1)
    mass = redness * (redness >= 0.5 * peak[:, None, None])
    total = mass.sum(axis=(1, 2)) + 1e-9
    rows, cols = np.arange(frames.shape[1]) + 0.5, np.arange(frames.shape[2]) + 0.5
    row = (mass.sum(axis=2) * rows).sum(axis=1) / total
    col = (mass.sum(axis=1) * cols).sum(axis=1) / total
    # the square's corner is floored (MazeCanvas.agent_corner): its centre sits half a pixel before the state
    states = np.stack([canvas.low_x + (col + 0.5) / canvas.scale_x, canvas.high_y - (row + 0.5) / canvas.scale_y], axis=1)
    return states, peak >= MIN_REDNESS


def vae_latent_spread(representation: Representation, frames: np.ndarray) -> tuple[float, float]:
    """RMS spread of the frames' posterior means in the VAE's own coordinates (before any refit),
    unweighted and under the method's weights; a VAE whose aggregate posterior matches N(0, I) has
    a spread below 1 (the posterior variances make up the rest)."""
    latents = representation.encode(frames) @ np.linalg.inv(representation.alignment) + representation.offset
    weights = representation.sample_weights(frames)
    weights = weights / weights.sum()
    centred = latents - weights @ latents
    unweighted = float(np.sqrt(np.mean(np.var(latents, axis=0))))
    return unweighted, float(np.sqrt(weights @ (centred**2).mean(axis=1)))


def run_job(job: Job) -> list[dict[str, Any]]:
    """Train the variant's representation on the job's skewed pool and measure its prior, once per read-out."""
    torch.set_num_threads(1)
    start = time.perf_counter()
    config = representation_config(job.env_id, job.variant)
    env = cast(PixelMazeEnv, gym.make(job.env_id, image_size=config.image_size).unwrapped)
    rng = np.random.default_rng(job.seed)
    pool_states = skewed_states(env, job, rng)
    pool = env.render_states(pool_states)
    representation = Representation(config, seed=job.seed)
    phases = [representation.train_phase(lambda n: pool[rng.integers(len(pool), size=n)]) for _ in range(job.phases)]
    trained = {
        "ess": float(np.mean([p["ess"] for p in phases])) / config.batch_size,
        "recon": float(phases[-1]["recon"]),
        "seconds": time.perf_counter() - start,
    }
    refit_frames = pool[rng.integers(len(pool), size=config.train_size)]
    spread, weighted_spread = vae_latent_spread(representation, refit_frames)
    rows = []
    for readout in job.readouts or ("",):
        if readout:  # the same trained VAE, its prior read in other acting coordinates
            representation.config = replace(config, **parse_variant(f"readout:{readout}")[1])
            representation.fit_coordinates(refit_frames)
        name = f"{job.variant}@{readout}" if readout else job.variant
        rows.append(
            {
                **asdict(job),
                "variant": name,
                "method": config.method,
                **trained,
                "vae_spread": spread,
                "vae_weighted_spread": weighted_spread,
                **measure_prior(representation, env, pool_states, job),
            }
        )
    return rows


def measure_prior(representation: Representation, env: PixelMazeEnv, pool_states: np.ndarray, job: Job) -> dict[str, Any]:
    """Where the prior N(0, I) in the representation's acting coordinates lands on the maze, and its trustworthiness."""
    n_cells = len(env.cells)
    pool_share = np.bincount(env.cell_index_of(pool_states), minlength=n_cells) / len(pool_states)
    rare = pool_share < job.rare
    far = env.cell_distance_from_start > np.median(env.cell_distance_from_start)  # the far half of the maze
    reference_states = env.sample_valid_states(N_REFERENCE, REFERENCE_SEED)
    reference_latents = representation.encode(env.render_states(reference_states))
    prior = (
        np.random.default_rng(job.seed + 1).standard_normal((job.prior_samples, representation.latent_dim)).astype(np.float32)
    )
    by_encoder = reference_states[nearest_index(prior, reference_latents)]
    by_decoder, shows_agent = locate_agent(representation.decode(prior), env.canvas)
    cells_encoder = env.cell_index_of(by_encoder)
    cells_decoder = env.geometry.cell_index_of(by_decoder[shows_agent])
    n_trust = 1000
    return {
        "rare_cells": int(rare.sum()),
        "rare_area": float(rare.mean()),
        "pool_share": pool_share.tolist(),
        "rare_share_encoder": float(rare[cells_encoder].mean()),
        "rare_share_decoder": float(rare[cells_decoder].sum() / job.prior_samples),  # no agent drawn: not rare
        "far_share_decoder": float(far[cells_decoder].sum() / job.prior_samples),
        "decoded_agent": float(shows_agent.mean()),
        "entropy_encoder": cell_entropy(cells_encoder, n_cells),
        "entropy_decoder": cell_entropy(cells_decoder, n_cells),
        "trustworthiness": trustworthiness(reference_states[:n_trust], reference_latents[:n_trust]),
        "by_encoder": by_encoder.tolist(),
        "by_decoder": by_decoder[shows_agent].tolist(),
    }


def t_interval(values: list[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two ends of its Student-t confidence interval (the mean twice for one value)."""
    values_ = np.asarray(values, dtype=np.float64)
    mean = float(values_.mean())
    if len(values_) < 2:
        return mean, mean, mean
    half = float(stats.t.ppf(0.5 + confidence / 2, len(values_) - 1) * values_.std(ddof=1) / math.sqrt(len(values_)))
    return mean, mean - half, mean + half


def summarise(results: list[dict[str, Any]], variants: list[str]) -> str:
    """A markdown table: per variant, each metric's mean [95 % CI] over seeds."""
    lines = [
        "| variant | seeds | " + " | ".join(METRICS) + " | s / job |",
        "|---|---|" + "---|" * len(METRICS) + "---|",
    ]
    for variant in variants:
        rows = [r for r in results if r["variant"] == variant]
        cells = []
        for key in METRICS:
            mean, low, high = t_interval([r[key] for r in rows])
            cells.append(f"{mean:.3f} [{low:.3f}, {high:.3f}]")
        lines.append(f"| {variant} | {len(rows)} | " + " | ".join(cells) + f" | {np.mean([r['seconds'] for r in rows]):.0f} |")
    seeds = sorted({r["seed"] for r in results})
    lines += [
        "",
        "Per seed (" + ", ".join(f"seed {s}" for s in seeds) + "):",
        "",
        "| variant | " + " | ".join(PER_SEED) + " |",
        "|---|" + "---|" * len(PER_SEED),
    ]
    for variant in variants:
        by_seed = {r["seed"]: r for r in results if r["variant"] == variant}
        cells = [" / ".join(f"{by_seed[s][key]:.3f}" if s in by_seed else "-" for s in seeds) for key in PER_SEED]
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    first = results[0]
    lines.append("")
    lines.append(
        f"Rare cells: {first['rare_cells']} of {len(first['pool_share'])} (pool share < {first['rare']:g}; "
        f"uniform goals would put {first['rare_area']:.3f} of their mass there, seed {first['seed']}'s pool)."
    )
    return "\n".join(lines)


def plot(results: list[dict[str, Any]], variants: list[str], env_id: str, out: Path) -> None:
    """Per variant (first seed), the pool's density per cell (grey) and where the prior samples land:
    through the encoder (top row) and through the decoder (bottom row; decodes that show an agent)."""
    from matplotlib.figure import Figure

    from sb3_drag.zoo.plots import _draw_walls, save_figure

    env = cast(PixelMazeEnv, gym.make(env_id, image_size=48).unwrapped)
    fig = Figure(figsize=(3.4 * len(variants), 6.8), layout="constrained")
    axes = fig.subplots(2, len(variants), squeeze=False)
    for column, variant in enumerate(variants):
        run = min((r for r in results if r["variant"] == variant), key=lambda r: r["seed"])
        share = np.asarray(run["pool_share"])
        for row, view in enumerate(("encoder", "decoder")):
            ax = axes[row, column]
            for centre, value in zip(env.cells, share):
                shade = 1.0 - min(1.0, value / share.max()) * 0.6
                ax.add_patch(_square(centre, (shade, shade, shade)))
            points = np.asarray(run[f"by_{view}"]).reshape(-1, 2)
            ax.scatter(points[:, 0], points[:, 1], s=3, c="tab:red", alpha=0.5, linewidths=0)
            _draw_walls(ax, env, env.cells)
            ax.set_title(
                f"{variant}, seed {run['seed']}, via the {view}\nrare share {run[f'rare_share_{view}']:.3f}, "
                f"entropy {run[f'entropy_{view}']:.2f}",
                fontsize=9,
            )
    save_figure(fig, out, "prior_on_maze")


def sweep_key(variants: list[str]) -> str | None:
    """The one override key that all variants set, on one method (a sweep); ``None`` otherwise."""
    parsed = [parse_variant(v) for v in variants]
    keys = {tuple(overrides) for _, overrides in parsed}
    if len(variants) < 2 or len({m for m, _ in parsed}) != 1 or len(keys) != 1 or len(next(iter(keys))) != 1:
        return None
    return next(iter(keys))[0]


def plot_sweep(results: list[dict[str, Any]], variants: list[str], key: str, out: Path) -> None:
    """Each metric against the swept setting: every seed as a dot, the mean over seeds as a line."""
    from matplotlib.figure import Figure

    from sb3_drag.zoo.plots import save_figure

    values = np.abs([parse_variant(v)[1][key] for v in variants])
    fig = Figure(figsize=(3.2 * len(METRICS), 3.0), layout="constrained")
    for ax, metric in zip(fig.subplots(1, len(METRICS)), METRICS):
        per_seed = [[r[metric] for r in results if r["variant"] == v] for v in variants]
        for value, points in zip(values, per_seed):
            ax.scatter([value] * len(points), points, s=12, c="tab:blue", alpha=0.6)
        ax.plot(values, [np.mean(points) for points in per_seed], c="tab:blue")
        ax.set_xscale("log")
        ax.set_xlabel(f"|{key}|" if key == "alpha" else key)
        ax.set_title(metric, fontsize=9)
    save_figure(fig, out, f"sweep_{key}")


def _square(centre: np.ndarray, colour: tuple[float, float, float]) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((centre[0] - 0.5, centre[1] - 0.5), 1.0, 1.0, facecolor=colour, edgecolor="none", zorder=0)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="sb3_drag/PixelMaze1-v0")
    parser.add_argument("--variants", nargs="+", default=["rig", "skewfit", "drag", "skewfit_clipped"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--skew", choices=["rollouts", "bfs"], default="rollouts")
    parser.add_argument("--episodes", type=int, default=200, help="pool size in episodes of 50 states")
    parser.add_argument("--tau", type=float, default=2.0, help="bfs skew: temperature of exp(-d / tau)")
    parser.add_argument("--phases", type=int, default=10, help="representation phases per job")
    parser.add_argument(
        "--rare", type=float, default=0.01, help="a cell is rare when it holds less than this share of the pool"
    )
    parser.add_argument("--prior-samples", type=int, default=1000)
    parser.add_argument(
        "--readouts",
        nargs="+",
        default=[],
        help="refit settings the same trained VAE is also read in, e.g. standardize_latents=false "
        "'standardize_weighted=true' 'min_latent_spread=1' (one row per variant and read-out)",
    )
    parser.add_argument("--jobs", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="processes, 1 torch thread each")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "imagination" / "maze1")
    args = parser.parse_args(argv)
    for variant in args.variants:  # fail before any job starts
        config = representation_config(args.env, variant)
        for readout in args.readouts:
            try:
                replace(config, **parse_variant(f"readout:{readout}")[1])
            except (TypeError, ValueError) as e:
                raise SystemExit(f"imagination.py: error: readout {readout!r}: {e}") from None
    jobs = [
        Job(
            variant,
            seed,
            args.env,
            args.skew,
            args.phases,
            args.episodes,
            args.tau,
            args.rare,
            args.prior_samples,
            tuple(args.readouts),
        )
        for seed in args.seeds
        for variant in args.variants
    ]
    jobs.sort(key=lambda job: parse_variant(job.variant)[0] != "drag")  # the longest (a weighter too) first
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = [row for rows in pool.map(run_job, jobs) for row in rows]
    wall = time.perf_counter() - start
    variants = [f"{v}@{r}" if r else v for v in args.variants for r in (args.readouts or [""])]
    table = summarise(results, variants)
    key = sweep_key(args.variants)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results))
    plot(results, variants, args.env, args.out)
    if key is not None:
        plot_sweep(results, args.variants, key, args.out)
    command = " ".join(["python benchmarks/imagination.py", *(argv if argv is not None else sys.argv[1:])])
    (args.out / "report.md").write_text(
        f"# Imagination benchmark: {args.env}, skew {args.skew}\n\n`{command}`\n\n{table}\n\n"
        f"Wall time: {wall / 60:.1f} min with {args.jobs} processes ({len(jobs)} jobs).\n\n![prior](prior_on_maze.png)\n"
        + (f"\n![sweep](sweep_{key}.png)\n" if key is not None else "")
    )
    print(table)
    print(f"wall time {wall / 60:.1f} min ({len(jobs)} jobs, {args.jobs} processes); report in {args.out}")
    return results


if __name__ == "__main__":
    main()
