"""Where a train.py run's time goes: a cProfile of it, summed into the parts the project tracks.

    python -m cProfile -o run.prof train.py --algo td3 --method drag -n 12000 --seed 0 -f /tmp/logs
    python benchmarks/profile_table.py run.prof

Each row is the cumulative time of the functions named (with cProfile's overhead, which weighs
most on many small Python calls); *of which* rows are parts of the row above them, counted
through the caller named. Under load the absolute times are inflated: compare shares and profiles
taken side by side.
"""

from __future__ import annotations

import argparse
import pstats

#: (row, [(file suffix, function name)], caller (file suffix, function name) or None, indented)
ROWS = [
    ("set-up (envs, representation, model, goals: plan_new_run)", [("cli/main.py", "plan_new_run")], None, False),
    ("learn() in all", [("off_policy_algorithm.py", "learn")], None, False),
    ("representation phases (run_phase)", [("callbacks.py", "run_phase")], None, True),
    ("of which train_phase", [("representation.py", "train_phase")], ("callbacks.py", "run_phase"), True),
    ("of which refresh_latents", [("buffer.py", "refresh_latents")], ("callbacks.py", "run_phase"), True),
    ("TD3 gradient steps (TD3.train)", [("td3/td3.py", "train")], ("off_policy_algorithm.py", "learn"), True),
    ("of which HER sampling (buffer.sample)", [("buffer.py", "sample")], ("td3/td3.py", "train"), True),
    (
        "env steps (VecEnv.step, latents included)",
        [("base_vec_env.py", "step")],
        ("off_policy_algorithm.py", "collect_rollouts"),
        True,
    ),
    (
        "of which the pixel env (DummyVecEnv.step_wait)",
        [("dummy_vec_env.py", "step_wait")],
        ("wrappers.py", "step_wait"),
        True,
    ),
    (
        "of which encoding (wrapper)",
        [("representation.py", "encode"), ("latent_cache.py", "encode")],
        ("wrappers.py", "step_wait"),
        True,
    ),
    (
        "acting (policy, noise)",
        [("off_policy_algorithm.py", "_sample_action")],
        ("off_policy_algorithm.py", "collect_rollouts"),
        True,
    ),
    (
        "replay buffer add",
        [("off_policy_algorithm.py", "_store_transition")],
        ("off_policy_algorithm.py", "collect_rollouts"),
        True,
    ),
    ("diagnostics callback", [("diagnostics.py", "_on_step")], None, True),
    ("goal frontier callback", [("frontier.py", "_on_rollout_end"), ("frontier.py", "_init_callback")], None, True),
    ("coverage evaluations", [("callbacks.py", "evaluate")], None, True),
    (
        "checkpoints and final files",
        [("cli/checkpoint.py", "write_checkpoint"), ("cli/checkpoint.py", "write_final_files")],
        None,
        False,
    ),
]


def _matches(key: tuple[str, int, str], where: tuple[str, str]) -> bool:
    return key[0].endswith(where[0]) and key[2] == where[1]


def cumulative(stats: pstats.Stats, functions: list[tuple[str, str]], caller: tuple[str, str] | None) -> tuple[float, int]:
    """Summed cumulative time and calls of ``functions`` (only the calls from ``caller`` when given)."""
    seconds, calls = 0.0, 0
    for key, (_, nc, _, ct, callers) in stats.stats.items():  # type: ignore[attr-defined]
        if not any(_matches(key, f) for f in functions):
            continue
        if caller is None:
            seconds, calls = seconds + ct, calls + nc
            continue
        for caller_key, values in callers.items():
            if _matches(caller_key, caller):
                seconds, calls = seconds + values[3], calls + values[1]
    return seconds, calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("profiles", nargs="+", help="cProfile output files (one column each)")
    args = parser.parse_args()
    columns = [pstats.Stats(path) for path in args.profiles]
    totals = [stats.total_tt for stats in columns]  # type: ignore[attr-defined]
    print("| part | " + " | ".join(f"{p}: s (calls, share)" for p in args.profiles) + " |")
    print("|---|" + "---|" * len(columns))
    print("| whole run | " + " | ".join(f"{t:.1f}" for t in totals) + " |")
    imports = [
        cumulative(stats, [("train.py", "<module>")], None)[0] - cumulative(stats, [("cli/main.py", "main")], None)[0]
        for stats in columns
    ]
    print(
        "| imports (train.py's module level) | "
        + " | ".join(f"{t:.1f} ({100 * t / total:.0f} %)" for t, total in zip(imports, totals))
        + " |"
    )
    for row, functions, caller, indented in ROWS:
        cells = []
        for stats, total in zip(columns, totals):
            seconds, calls = cumulative(stats, functions, caller)
            cells.append(f"{seconds:.1f} ({calls}, {100 * seconds / total:.0f} %)")
        print(f"| {'&nbsp;&nbsp;' if indented else ''}{row} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
