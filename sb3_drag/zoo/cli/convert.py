"""``python -m sb3_drag.zoo.cli.convert --trust-pickle RUN``: a run folder from before run folders held
no pickle, rewritten in today's format.

Its checkpoints' ``state.pt`` (a pickle then) and ``replay_buffer.pkl``, and the final
``replay_buffer.pkl``, are unpickled (which runs any code they hold: only for a folder whose
writer you trust) and written again as plain data (:mod:`sb3_drag.plain`); each checkpoint is
then sealed with a new manifest. ``model.zip`` files are unchanged: they load without unpickling.
A crash leaves each file whole, and the command can be run again.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.save_util import load_from_zip_file

from sb3_drag.checks import USAGE_EXIT_CODE, UsageError, file_errors
from sb3_drag.zoo.cli.assembly import RUNTIME_KEYS
from sb3_drag.zoo.cli.checkpoint import FORMAT_VERSION, seal
from sb3_drag.files import atomic_path
from sb3_drag.plain import save_arrays, save_state, snapshot
from sb3_drag.zoo.results import OLD_REPLAY_BUFFER_FILE, REPLAY_BUFFER_FILE, checkpoint_folders


def _convert_buffer(old: Path) -> None:
    """``replay_buffer.pkl`` → ``replay_buffer.npz`` beside it."""
    with old.open("rb") as f:
        buffer = pickle.load(f)
    with atomic_path(old.with_name(REPLAY_BUFFER_FILE)) as tmp:
        save_arrays(snapshot(buffer), tmp)
    old.unlink()


def convert_checkpoint(folder: Path) -> None:
    """Rewrite one checkpoint's pickles as plain data and seal it again (trusting its pickles).

    :param folder: ``<run>/checkpoints/step_<N>``
    """
    state: dict[str, Any] = torch.load(folder / "state.pt", map_location="cpu", weights_only=False)
    if isinstance(state["env"].get("envs"), bytes):
        state["env"]["envs"] = snapshot(pickle.loads(state["env"]["envs"]))
    if "model" not in state:
        data = load_from_zip_file(folder / "model.zip", device="cpu", load_data=True)[0] or {}
        state["model"] = {key: snapshot(data.get(key)) for key in RUNTIME_KEYS}
    state["format_version"] = FORMAT_VERSION
    with atomic_path(folder / "state.pt") as tmp:
        save_state(state, tmp)
    if (folder / OLD_REPLAY_BUFFER_FILE).exists():
        _convert_buffer(folder / OLD_REPLAY_BUFFER_FILE)
    seal(folder)


def convert_run(run_dir: Path) -> list[str]:
    """Convert every pickled file of a run folder; returns what was converted.

    :param run_dir: the run folder (``logs/<algo>/<EnvName>_<id>``)
    :raises UsageError: when it is no run folder
    """
    if not (run_dir / "checkpoints").is_dir() and not (run_dir / OLD_REPLAY_BUFFER_FILE).is_file():
        raise UsageError(f"{str(run_dir)!r} has no checkpoints/ and no {OLD_REPLAY_BUFFER_FILE}: give a run folder")
    done = []
    for folder in checkpoint_folders(run_dir / "checkpoints"):
        if (folder / OLD_REPLAY_BUFFER_FILE).exists() or not (folder / REPLAY_BUFFER_FILE).exists():
            with file_errors(f"{str(folder)!r} cannot be converted"):
                convert_checkpoint(folder)
            done.append(folder.name)
    if (run_dir / OLD_REPLAY_BUFFER_FILE).is_file():
        with file_errors(f"{str(run_dir / OLD_REPLAY_BUFFER_FILE)!r} cannot be converted"):
            _convert_buffer(run_dir / OLD_REPLAY_BUFFER_FILE)
        done.append(OLD_REPLAY_BUFFER_FILE)
    return done


def main(argv: list[str] | None = None) -> int:
    """Run the conversion with ``argv`` (default ``sys.argv[1:]``); returns the exit status (2: bad input)."""
    parser = argparse.ArgumentParser(prog="python -m sb3_drag.zoo.cli.convert", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="the run folder to convert in place")
    parser.add_argument(
        "--trust-pickle", action="store_true", help="unpickle its files: do it only if you trust who wrote them"
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if not args.trust_pickle:
            raise UsageError(
                "converting unpickles the run's files, which runs any code they hold: "
                "add --trust-pickle if you trust whoever wrote the folder"
            )
        done = convert_run(Path(args.run_dir))
    except UsageError as e:
        print(f"convert: error: {e}", file=sys.stderr)
        return USAGE_EXIT_CODE
    print(f"converted {', '.join(done)}" if done else f"{args.run_dir} holds no pickled file: nothing to convert")
    return 0


if __name__ == "__main__":
    sys.exit(main())
