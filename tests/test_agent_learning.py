"""The default cpu-scale run does not pin its agent, and its VAE does not collapse (slow: real train.py runs on PixelMaze1)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[1]
LEARNING_STARTS = 2500  # zoo_configs/td3.yml


@pytest.mark.slow
def test_default_td3_run_keeps_acting_like_its_warm_up(tmp_path: Path) -> None:
    """After learning_starts, saturated actions and pushes into walls stay near their warm-up rates.

    Before the fixes of docs/agent-learning.md, 43-53 % of action components sat at the bound and
    81-96 % of steps left the frame unchanged from the first thousand updates on.
    """
    command = [sys.executable, str(REPO / "train.py"), "--algo", "td3", "--method", "drag", "--seed", "0", "-n", "6000",
               "--eval-freq", "-1", "--num-threads", "1", "--device", "cpu", "-f", str(tmp_path)]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=1500)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = pd.read_csv(next(tmp_path.rglob("progress.csv")))
    steps = rows["time/total_timesteps"].ffill()
    warm, after = rows[steps <= LEARNING_STARTS], rows[steps > LEARNING_STARTS + 500]
    for key in ("diagnostics/saturated_actions", "diagnostics/pinned_steps"):
        assert after[key].mean() <= 2 * warm[key].mean() + 0.01, (key, warm[key].mean(), after[key].mean())
    assert after["diagnostics/unchanged_frames"].mean() < 0.4  # pinned runs: 0.81-0.96
    relabelled = after["diagnostics/relabelled_reward"].dropna()
    assert len(relabelled) and relabelled.max() < 0.9  # 1.0 when the latent space is squeezed below δ


@pytest.mark.slow
def test_the_default_beta_keeps_the_online_vae_out_of_posterior_collapse(tmp_path: Path) -> None:
    """RIG seed 0, the default command to 15k steps (phases at 2.5k, 7.5k, 12.5k).

    At the cpu scale's β = 0.7 the KL of every phase stays above 3 nats (docs/agent-learning.md: all
    100k-step runs). At the paper's β = 2 this run collapses to the prior: KL 43, 0.89, 0.24 nats,
    then below 0.01 for the rest of a 100k-step run, whose coverage stays at 3-5 %.
    """
    command = [sys.executable, str(REPO / "train.py"), "--algo", "td3", "--method", "rig", "--seed", "0", "-n", "15000",
               "--eval-freq", "-1", "--num-threads", "1", "--device", "cpu", "-f", str(tmp_path)]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=1500)
    assert result.returncode == 0, result.stderr[-2000:]
    kl = pd.read_csv(next(tmp_path.rglob("progress.csv")))["representation/kl"].dropna()
    assert len(kl) == 3 and kl.min() > 1.0, kl.tolist()
