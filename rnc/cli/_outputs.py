"""Where a command writes, and its HTML replays: the output checks and the page options."""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError
from ._options import float_list

#: The frame rate of a replay when --fps is not given [frames/s].
DEFAULT_FPS = 30.0


def add_replay_options(parser: argparse.ArgumentParser, pages: str) -> None:
    """``--html``: write an HTML replay of each run into ``--out``; what the pages show.

    ``pages``: what the pages are called there, for the help (``run.html``).
    """
    parser.add_argument("--html", action="store_true",
                        help=f"also write an HTML replay of each run into --out ({pages})")
    add_page_options(parser, " (with --html)")


def add_page_options(parser: argparse.ArgumentParser, text: str = "") -> None:
    """What a replay page shows: ``--fps``, ``--camera``, ``--ghost/--no-ghost``.

    ``text``: said after each option's help (when the pages are written).
    """
    parser.add_argument("--fps", type=float,
                        help=f"replay frame rate [frames/s]{text} (default: {DEFAULT_FPS:g})")
    add_camera_option(parser)
    # None when not given: a ghost option without pages is refused (replay_options).
    parser.add_argument("--ghost", action=argparse.BooleanOptionalAction, default=None,
                        help="draw the reference arm (q_ref) as a translucent green ghost "
                             "where it differs from the arm (default: --ghost)")


def replay_options(args: argparse.Namespace) -> None:
    """Refuse ``--fps``, ``--camera`` and ``--ghost/--no-ghost`` without ``--html``.

    Raises:
        ConfigError: one of them given without ``--html`` (it would be ignored).
    """
    for flag, value in (("--fps", args.fps), ("--camera", args.camera),
                        ("--ghost" if args.ghost else "--no-ghost", args.ghost)):
        if value is not None and not args.html:
            raise ConfigError(f"{flag} is for the HTML replays; without --html there are "
                              "none: add --html or drop it")


def add_camera_option(parser: argparse.ArgumentParser) -> None:
    """``--camera X,Y,Z[,TX,TY,TZ]``: where a replay's view starts."""
    parser.add_argument("--camera", type=_camera, metavar="X,Y,Z[,TX,TY,TZ]",
                        help="replay camera position [m] in the world frame, and the point "
                             "it looks at (default: a diagonal view framing the arm over the "
                             "run, looking at its centre)")


def _camera(text: str) -> tuple[float, ...]:
    values = float_list(text)
    if len(values) not in (3, 6):
        raise argparse.ArgumentTypeError(f"expected 3 or 6 comma-separated numbers "
                                         f"(position, then target), got {text!r}")
    return values


def check_out_dir(path: Path) -> Path:
    """Check, before any work, that the output folder can be made and written.

    Nothing is created: the first file written makes the folder.

    Raises:
        ConfigError: it is a file, a dangling link, too long, or not writable.
    """
    if path.is_symlink() and not path.exists():
        raise ConfigError(f"--out {path} is a dangling symbolic link")
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {path} exists and is not a folder")
    limit = os.pathconf("/", "PC_NAME_MAX")
    if any(len(part) > limit for part in path.parts):
        raise ConfigError(f"--out {path}: a name is longer than {limit} characters")
    existing = path
    while not existing.exists():
        existing = existing.parent
    try:
        # Permission bits say little to root; a file made and removed says it all.
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise ConfigError(f"--out {path} cannot be written ({existing}: "
                          f"{error.strerror})") from error
    return path


def check_html(path: Path | None) -> None:
    """Refuse an HTML replay path that is a folder.

    Raises:
        ConfigError: naming it.
    """
    if path is not None and path.is_dir():
        raise ConfigError(f"{path} is a folder; the HTML replay is written there: remove or "
                          "rename it, or choose another --out")


def check_outputs(outputs: Sequence[Path], inputs: Sequence[Path] = ()) -> None:
    """Refuse an output that is an input or another output of the same command.

    Raises:
        ConfigError: naming the path.
    """
    seen: dict[str, Path] = {os.path.realpath(p): p for p in inputs}
    for path in outputs:
        real = os.path.realpath(path)
        if real in seen:
            raise ConfigError(f"{path} is also {seen[real]}, an input or another output of "
                              "this command; choose another path")
        seen[real] = path


def export(rollout: Any, robot: Any, path: Path, args: argparse.Namespace, title: str,
           package_dirs: Sequence[Path] = (), details: Sequence[str] = ()) -> None:
    """Write a replay as ``add_page_options``' flags say, and what it cost.

    Called after every other output is written: a failing replay loses nothing else.
    """
    from ..viz.replay import Camera, export_html

    view = None
    if args.camera is not None:
        x, y, z, *target = map(float, args.camera)
        view = Camera((x, y, z), None if not target else (target[0], target[1], target[2]))
    fps = DEFAULT_FPS if args.fps is None else float(args.fps)
    info = export_html(rollout, path, robot, fps=fps, title=title,
                       ghost=args.ghost is not False, package_dirs=package_dirs, camera=view,
                       details=details)
    print(f"wrote {info.path} ({info.size_bytes / 1e6:.1f} MB, {info.frames} frames at "
          f"{info.fps:g} fps, {info.seconds:.1f} s)")
