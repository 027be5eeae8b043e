"""Self-contained HTML replays of a run, built with meshcat without any server.

meshcat's ``Visualizer`` talks to a "window"; its default window starts a ZMQ/websocket
server process listening on all interfaces. Here the window is :class:`_SceneWindow`, an
in-process stand-in that keeps the commands in meshcat's own scene tree
(``meshcat.servers.tree``) and renders the page the way meshcat's server renders
``static_html()`` (its ``create_command`` and bundled ``main.min.js``). No process is
started and no socket is opened, so nothing can be left behind on any exit path.
Pinocchio's ``MeshcatVisualizer`` draws the URDF's visuals; each geometry is sent once,
and the animation holds only per-frame transforms.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from . import _signals
from ._io import write_atomic
from .exceptions import ReplayError, RncError
from .robot import Robot
from .rollout import Rollout

#: Colour of the reference ("ghost") arm, RGBA.
GHOST_RGBA = (0.2, 0.8, 0.3, 0.25)
#: Colour of the end-effector path, 0xRRGGBB.
PATH_COLOR = 0xE03030

#: The most animation frames one page holds (10 min at 30 fps).
MAX_FRAMES = 18_000

PAGE = """<!DOCTYPE html>
<html>
  <head><meta charset="utf-8"><title>{title}</title></head>
  <body>
    <div id="meshcat-pane"></div>
    <script>
{mainminjs}
    </script>
    <script>
      var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
    </script>
    <style>
      body {{ margin: 0; }}
      #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
    </style>
  </body>
</html>
"""


@dataclass(frozen=True)
class ReplayInfo:
    """What an export wrote.

    Attributes:
        path: the HTML file.
        size_bytes: its size.
        frames: animation frames.
        fps: frame rate [1/s].
        seconds: export wall time [s].
        geometries: names of the arm's visuals drawn.
    """

    path: Path
    size_bytes: int
    frames: int
    fps: float
    seconds: float
    geometries: tuple[str, ...]


class _SceneWindow:
    """An in-process meshcat window: records commands in a scene tree, serves none."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [part for part in data["path"].split("/") if part]
        packed = umsgpack.packb(data)
        # The same bookkeeping as meshcat's ZMQWebSocketBridge.handle_zmq.
        if kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_object":
            find_node(self.tree, path).object = packed
            find_node(self.tree, path).properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()

    def html(self, title: str) -> str:
        from meshcat.servers.tree import walk
        from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(create_command(node.object))
            commands.extend(create_command(p) for p in node.properties)
            if node.transform is not None:
                commands.append(create_command(node.transform))
            if node.animation is not None:
                commands.append(create_command(node.animation))
        mainminjs = (Path(VIEWER_ROOT) / "main.min.js").read_text()
        return PAGE.format(title=escape(title), mainminjs=mainminjs,
                           commands="".join(commands))

    def get_image(self) -> None:  # pinocchio probes for it; a page has no image
        raise ReplayError("a static replay cannot capture images")


def end_effector_frame(robot: Robot) -> int:
    """The body frame farthest down the chain: the last frame on the last joint."""
    import pinocchio as pin

    model = robot.model
    last_joint = model.njoints - 1
    candidates = [i for i, f in enumerate(model.frames)
                  if f.parentJoint == last_joint and f.type == pin.FrameType.BODY]
    return candidates[-1] if candidates else len(model.frames) - 1


def export_html(
    rollout: Rollout,
    path: str | Path,
    robot: Robot | None = None,
    *,
    fps: float = 30.0,
    ghost: bool = True,
    end_effector_path: bool = True,
    title: str = "rnc replay",
    package_dirs: Sequence[str | Path] = (),
) -> ReplayInfo:
    """Write one self-contained HTML page that animates ``rollout``.

    Args:
        rollout: the run.
        path: the HTML file to write.
        robot: the arm; None loads it from ``rollout.robot`` (untrusted: the catalog's
            arms from the catalog, any other URDF through the gate with ``package_dirs``).
        fps: animation frame rate [1/s]; frames are sampled from the log.
        ghost: draw a translucent arm along the reference.
        end_effector_path: draw the end effector's path as a line.
        title: the page title (escaped).
        package_dirs: folders for the ``package://`` meshes of a robot loaded from the
            rollout; the rollout's own are not trusted.

    Raises:
        ReplayError: meshcat is missing, the robot's joints are not the run's, or the
            scene could not be built.
    """
    start = time.perf_counter()
    if not fps > 0:
        raise ReplayError(f"fps must be > 0, got {fps}")
    if len(rollout.t) == 0:
        raise ReplayError("the rollout is empty: nothing to replay")
    frames = rollout.duration * fps + 1
    if frames > MAX_FRAMES:
        raise ReplayError(f"{rollout.duration:g} s at {fps:g} fps is {frames:.0f} frames, more "
                          f"than {MAX_FRAMES}; lower --fps")
    _require_meshcat()
    if robot is None:
        robot = _rollout_robot(rollout, package_dirs)
    if tuple(robot.joint_names) != tuple(rollout.joint_names):
        raise ReplayError(f"the run's joints {list(rollout.joint_names)} are not the robot's "
                          f"{robot.joint_names}")
    try:
        html, frames = _render_page(rollout, robot, fps=fps, ghost=ghost,
                                    end_effector_path=end_effector_path, title=title)
    except RncError:
        raise
    except Exception as error:
        # meshcat and pinocchio raise anything; callers need one error type to catch.
        raise ReplayError(f"replay export failed: {type(error).__name__}: {error}") from error
    target_path = write_atomic(path, lambda handle: handle.write(html.encode()))
    return ReplayInfo(
        path=target_path, size_bytes=target_path.stat().st_size, frames=frames, fps=fps,
        seconds=time.perf_counter() - start,
        geometries=tuple(obj.name for obj in robot.visual_model.geometryObjects))


def _require_meshcat() -> None:
    """Import the optional replay dependencies up front, before any work is done.

    Raises:
        ReplayError: one of them is missing.
    """
    # Imported only to fail early; the steps below import what they use.
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry  # noqa: F401
        import pinocchio  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer  # noqa: F401
    except ImportError as error:
        raise ReplayError(f"replays need meshcat: {error}") from error


def _rollout_robot(rollout: Rollout, package_dirs: Sequence[str | Path] = ()) -> Robot:
    """The arm named by ``rollout.robot``, loaded as an untrusted description.

    Raises:
        ReplayError: the rollout names no robot.
    """
    from .catalog import robot_from_description

    if not rollout.robot:
        raise ReplayError("the rollout does not say which robot it is; pass robot=")
    return robot_from_description(rollout.robot, package_dirs)


def _render_page(rollout: Rollout, robot: Robot, *, fps: float, ghost: bool,
                 end_effector_path: bool, title: str) -> tuple[str, int]:
    """Build the scene and its animation in memory and render them as one HTML page.

    Args:
        rollout: the run, not empty.
        robot: the arm.
        fps: animation frame rate [1/s], > 0.
        ghost: draw a translucent arm along the reference.
        end_effector_path: draw the end effector's path as a line.
        title: the page title.

    Returns:
        The page and its number of animation frames.
    """
    import meshcat

    window = _SceneWindow()
    viewer = meshcat.Visualizer(window=window)
    arm, shadow = _load_arms(viewer, robot, ghost)
    rows = _frame_rows(rollout, fps)
    animation = _animate(viewer, rollout, rows, fps, arm, shadow)
    if end_effector_path:
        _draw_end_effector_path(viewer, rollout, robot)
    viewer.set_animation(animation, play=True, repetitions=1)
    return window.html(title), len(rows)


def _load_arms(viewer: Any, robot: Robot, ghost: bool) -> tuple[Any, Any | None]:
    """Send the arm's visuals, and the reference arm's if ``ghost``, to ``viewer``.

    Args:
        viewer: the meshcat visualizer.
        robot: the arm.
        ghost: also load a translucent copy for the reference.

    Returns:
        Pinocchio's visualizer of the arm and of the reference arm (None without ghost).
    """
    from pinocchio.visualize import MeshcatVisualizer

    arm = MeshcatVisualizer(robot.model, None, robot.visual_model)
    arm.initViewer(viewer=viewer)
    arm.loadViewerModel(rootNodeName="arm")
    if not ghost:
        return arm, None
    shadow = MeshcatVisualizer(robot.model, None, robot.visual_model)
    shadow.initViewer(viewer=viewer)
    shadow.loadViewerModel(rootNodeName="reference", visual_color=list(GHOST_RGBA))
    return arm, shadow


def _frame_rows(rollout: Rollout, fps: float) -> np.ndarray:
    """The log rows shown at each animation frame, sampled at ``fps`` [1/s]."""
    times = np.arange(0.0, rollout.duration + 0.5 / fps, 1.0 / fps)
    return np.clip(np.searchsorted(rollout.t, times), 0, len(rollout.t) - 1)


def _animate(viewer: Any, rollout: Rollout, rows: np.ndarray, fps: float, arm: Any,
             shadow: Any | None) -> Any:
    """Record the arm's (and the reference arm's) pose at every frame.

    Args:
        viewer: the meshcat visualizer the arms were loaded into.
        rollout: the run.
        rows: the log row shown at each frame.
        fps: frame rate [1/s].
        arm: Pinocchio's visualizer of the arm.
        shadow: Pinocchio's visualizer of the reference arm, or None.

    Returns:
        The meshcat animation, holding only per-frame transforms.
    """
    import meshcat.animation

    animation = meshcat.animation.Animation(default_framerate=fps)
    for frame, row in enumerate(rows):
        _signals.poll()  # a long export stops at Ctrl-C; nothing is written until the end
        with animation.at_frame(viewer, frame) as target:
            for visualizer, q in ((arm, rollout.q[row]), (shadow, rollout.q_ref[row])):
                if visualizer is None:
                    continue
                # display() sends to its viewer; point it at the frame for one call only.
                visualizer.viewer = target
                visualizer.display(q)
                visualizer.viewer = viewer
    return animation


def _draw_end_effector_path(viewer: Any, rollout: Rollout, robot: Robot) -> None:
    """Draw the end effector's path over the run as a line.

    Args:
        viewer: the meshcat visualizer.
        rollout: the run.
        robot: the arm.
    """
    import meshcat.geometry as mg
    import pinocchio as pin

    frame_id = end_effector_frame(robot)
    data = robot.model.createData()
    points = []
    # At most about 2000 points: enough for a smooth line, small enough for the page.
    for row in range(0, len(rollout.t), max(1, len(rollout.t) // 2000)):
        pin.framesForwardKinematics(robot.model, data, rollout.q[row])
        points.append(data.oMf[frame_id].translation.copy())
    viewer["end_effector_path"].set_object(mg.Line(
        mg.PointsGeometry(np.array(points).T),
        mg.LineBasicMaterial(color=PATH_COLOR, linewidth=2)))
