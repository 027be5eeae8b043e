"""A trajectory of the user's: waypoints from a CSV file, interpolated C2.

``--trajectory FILE.csv``: :class:`Trajectory` holds the waypoints (read and checked as
untrusted data), :class:`TrajectoryReference` follows them through every waypoint and is
checked against the arm's limits before a run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ConfigError
from .references import Reference

if TYPE_CHECKING:
    from ..urdf.robot import Robot

#: The reference of a run that follows a user's waypoints (``RunSpec.trajectory``).
TRAJECTORY = "trajectory"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Joint positions at given times, as a user writes them (``--trajectory FILE.csv``).

    Equal when their numbers are (a digest of them, so that specs holding one hash fast).

    Attributes:
        times: waypoint times, increasing, the first >= 0 [s], (n,), n >= 2.
        positions: joint positions at those times [rad or m], (n, d).
        joint_names: the joints of the columns, when the file's header names them (the
            columns then go to the arm's joints by name), else None (in model order).
        source: where it came from (a file name), for messages.
        lines: the file line of each waypoint (for messages), when read from a file.
    """

    times: np.ndarray
    positions: np.ndarray
    joint_names: tuple[str, ...] | None = None
    source: str = "the trajectory"
    lines: tuple[int, ...] | None = None
    #: SHA-256 of the numbers and the joint names (what equality compares)
    digest: str = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from ..budgets import MAX_JOINTS, MAX_TRAJECTORY_ROWS

        times = np.array(self.times, dtype=float)
        positions = np.array(self.positions, dtype=float)
        if positions.ndim == 1:
            positions = positions[:, None]
        where = self.source
        if times.ndim != 1 or positions.ndim != 2 or len(times) != len(positions):
            raise ConfigError(f"{where}: times must be (n,) and positions (n, joints), got "
                              f"{times.shape} and {positions.shape}")
        if not 2 <= len(times) <= MAX_TRAJECTORY_ROWS:
            raise ConfigError(f"{where}: {len(times)} waypoints; a trajectory needs 2 to "
                              f"{MAX_TRAJECTORY_ROWS} (rnc.budgets.MAX_TRAJECTORY_ROWS)")
        if not 1 <= positions.shape[1] <= MAX_JOINTS:
            raise ConfigError(f"{where}: {positions.shape[1]} joint columns; 1 to "
                              f"{MAX_JOINTS} (rnc.budgets.MAX_JOINTS)")
        if self.lines is not None and len(self.lines) != len(times):
            raise ConfigError(f"{where}: {len(self.lines)} line numbers for {len(times)} "
                              "waypoints")

        for name, values in (("time", times), ("position", positions)):
            bad = np.argwhere(~np.isfinite(values))
            if len(bad):
                raise ConfigError(f"{where}: {self.row(int(bad[0][0]))} has a {name} that "
                                  "is not a finite number")
        if times[0] < 0.0:
            raise ConfigError(f"{where}: the first time is {times[0]:g} s; times start at "
                              "0 or later [s]")
        steps = np.diff(times)
        if np.any(steps <= 0.0):
            k = int(np.argmax(steps <= 0.0))
            raise ConfigError(f"{where}: times must increase: {self.row(k + 1)} is at "
                              f"{times[k + 1]:g} s, {self.row(k)} at {times[k]:g} s")
        if self.joint_names is not None and len(self.joint_names) != positions.shape[1]:
            raise ConfigError(f"{where}: {len(self.joint_names)} joint names for "
                              f"{positions.shape[1]} columns")
        import hashlib

        digest = hashlib.sha256(times.tobytes())
        digest.update(positions.tobytes())
        digest.update(repr(self.joint_names).encode())
        for array in (times, positions):
            array.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "digest", digest.hexdigest())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Trajectory) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __repr__(self) -> str:
        return (f"Trajectory({self.source}: {len(self.times)} waypoints of "
                f"{self.positions.shape[1]} joints over {self.times[-1]:g} s)")

    def row(self, k: int) -> str:
        """Waypoint ``k`` (0-based) as messages name it: its number, and its file line."""
        line = "" if self.lines is None else f" (line {self.lines[k]})"
        return f"waypoint {k + 1}{line}"

    def span(self, t: float) -> str:
        """Where time ``t`` [s] is on the curve, for messages: the waypoints around it."""
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        if k < 0 or k >= len(self.times) - 1 or t == self.times[k]:
            return f"at {self.row(min(max(k, 0), len(self.times) - 1))}"
        return f"between {self.row(k)} and {self.row(k + 1)}"

    @property
    def end_time(self) -> float:
        """The last waypoint's time [s]: the reference holds its positions from then on."""
        return float(self.times[-1])

    @classmethod
    def read(cls, path: str | Path) -> Trajectory:
        """Read a CSV file: time [s], then one position per joint [rad or m], a row each.

        The file is untrusted data: a regular file of at most
        :data:`~rnc.budgets.MAX_TRAJECTORY_BYTES`, UTF-8, at most
        :data:`~rnc.budgets.MAX_TRAJECTORY_ROWS` rows of numbers, every row as long as
        the first. Blank lines and lines starting with ``#`` are skipped. A first row
        that is not numbers is a header: if its cells after the first are the arm's
        joint names, the columns go to those joints (in any order), else they are in
        model order. A time may carry a unit in the header only (``time [s]``).

        Raises:
            ConfigError: naming the file, the line and the column of what is wrong.
        """
        path = Path(path)
        rows, lines, header = _parse(_read_text(path), path)
        table = np.array(rows, dtype=float)
        names = None if header is None else tuple(header[1:])
        return cls(table[:, 0], table[:, 1:], names, str(path), tuple(lines))

    def for_joints(self, joint_names: Sequence[str]) -> Trajectory:
        """The columns of the arm's joints, in its order.

        Raises:
            ConfigError: not one column per joint (by name when the header names joints).
        """
        joints = tuple(joint_names)
        names = self.joint_names
        if names is not None and set(names) & set(joints):
            missing = [name for name in joints if name not in names]
            other = [name for name in names if name not in joints]
            if missing or other:
                raise ConfigError(f"{self.source}: the header names the joints "
                                  f"{', '.join(names)}; the arm's are {', '.join(joints)}"
                                  + (f" (no column for {', '.join(missing)})" if missing else "")
                                  + (f" ({', '.join(other)}: not the arm's)" if other else ""))
            order = [names.index(name) for name in joints]
            return Trajectory(self.times, self.positions[:, order], joints, self.source,
                              self.lines)
        if self.positions.shape[1] != len(joints):
            # A header that names none of the arm's joints may name another arm's.
            labels = "" if names is None else (f" ({', '.join(names)}: none of them a "
                                                "joint of the arm)")
            raise ConfigError(f"{self.source} has {self.positions.shape[1]} joint columns"
                              f"{labels}; the arm drives {len(joints)} ({', '.join(joints)})")
        return self


def _read_text(path: Path) -> str:
    """A trajectory file's text: a regular file within the budget, UTF-8, no NUL."""
    from .._io import read_regular
    from ..budgets import MAX_TRAJECTORY_BYTES
    from ..exceptions import NotRegularFileError

    try:
        data = read_regular(path, follow=True, max_bytes=MAX_TRAJECTORY_BYTES)
    except FileNotFoundError:
        raise ConfigError(f"no such trajectory file: {path}") from None
    except NotRegularFileError as error:
        raise ConfigError(f"{error}; give the trajectory's CSV file") from error
    if len(data) > MAX_TRAJECTORY_BYTES:
        raise ConfigError(f"{path} has more than {MAX_TRAJECTORY_BYTES} bytes "
                          "(rnc.budgets.MAX_TRAJECTORY_BYTES): thin the trajectory out")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path} is not UTF-8 text ({error})") from None
    if "\0" in text:
        raise ConfigError(f"{path} holds NUL characters: not a CSV file")
    return text


def _parse(text: str, path: Path) -> tuple[list[list[float]], list[int], list[str] | None]:
    """The rows of numbers of a trajectory file, their line numbers, and its header."""
    import csv
    import io

    from ..budgets import MAX_JOINTS, MAX_TRAJECTORY_ROWS

    rows: list[list[float]] = []
    lines: list[int] = []
    header: list[str] | None = None
    width = 0
    reader = csv.reader(io.StringIO(text), strict=True)
    try:
        for cells in reader:
            line = reader.line_num
            if not cells or not "".join(cells).strip() or cells[0].lstrip().startswith("#"):
                continue
            if width == 0:
                width = len(cells)
                if not 2 <= width <= 1 + MAX_JOINTS:
                    raise ConfigError(f"{path}, line {line}: {width} columns; a trajectory "
                                      f"has a time and 1 to {MAX_JOINTS} joints")
                if not _numbers(cells):
                    header = [cell.strip() for cell in cells]
                    continue
            if len(cells) != width:
                raise ConfigError(f"{path}, line {line}: {len(cells)} columns where the "
                                  f"first row has {width}")
            if len(rows) == MAX_TRAJECTORY_ROWS:
                raise ConfigError(f"{path} has more than {MAX_TRAJECTORY_ROWS} rows "
                                  "(rnc.budgets.MAX_TRAJECTORY_ROWS): thin it out")
            rows.append(_row(cells, path, line))
            lines.append(line)
    except csv.Error as error:
        raise ConfigError(f"{path}, line {reader.line_num}: {error}") from None
    if not rows:
        raise ConfigError(f"{path} has no rows of numbers (time [s], then a position per "
                          "joint)")
    return rows, lines, header


def _row(cells: Sequence[str], path: Path, line: int) -> list[float]:
    row = []
    for column, cell in enumerate(cells, start=1):
        try:
            row.append(float(cell))
        except ValueError:
            raise ConfigError(f"{path}, line {line}, column {column}: "
                              f"{cell.strip()[:40]!r} is not a number") from None
    return row


def _numbers(cells: Sequence[str]) -> bool:
    try:
        for cell in cells:
            float(cell)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class TrajectoryReference(Reference):
    """A user's trajectory, C2: a quintic Hermite curve through every waypoint.

    At each waypoint the velocity and acceleration are those of the parabola through it
    and its neighbours (exact on a monotone quadratic); zero at the first and the last
    (the arm starts at rest and holds the last waypoint) and where a joint turns or stops
    (its slopes before and after are of opposite signs or zero), so that the curve does not
    overshoot a waypoint where the motion turns or holds. Between waypoints the quintic
    matches position, velocity and acceleration at both ends, so the curve and its first
    two derivatives are continuous. Before the first time the reference holds the first
    waypoint, after the last time the last one.

    Attributes:
        trajectory: the waypoints.
    """

    trajectory: Trajectory

    def __post_init__(self) -> None:
        t, y = self.trajectory.times, self.trajectory.positions
        h = np.diff(t)[:, None]
        slope = np.diff(y, axis=0) / h
        v, a = np.zeros_like(y), np.zeros_like(y)
        left, right = h[:-1], h[1:]
        v[1:-1] = (right * slope[:-1] + left * slope[1:]) / (left + right)
        a[1:-1] = 2.0 * (slope[1:] - slope[:-1]) / (left + right)
        turns = slope[:-1] * slope[1:] <= 0.0  # an extremum or a hold: no overshoot there
        v[1:-1][turns] = 0.0
        a[1:-1][turns] = 0.0
        for array in (v, a):
            array.flags.writeable = False
        object.__setattr__(self, "_knots", (v, a))
        # The loop asks for increasing times: the current segment's coefficients are kept.
        object.__setattr__(self, "_segment", [-1, None])
        zeros = np.zeros(y.shape[1])
        zeros.flags.writeable = False
        object.__setattr__(self, "_zeros", zeros)

    @property
    def goal_time(self) -> float:
        """See :attr:`Reference.goal_time`: the last waypoint's time."""
        return self.trajectory.end_time

    def _coefficients(self, i: np.ndarray | int) -> np.ndarray:
        """The quintics of segments ``i``: (..., 6, d), p(s) = sum c_k s^k, s = t - t_i."""
        t, y = self.trajectory.times, self.trajectory.positions
        v, a = self._knots  # type: ignore[attr-defined]
        j = np.add(i, 1)
        h = np.asarray(t[j] - t[i])[..., None]
        y0, y1, v0, v1, a0, a1 = y[i], y[j], v[i], v[j], a[i], a[j]
        delta = y1 - y0
        c3 = (20.0 * delta - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h * h) / (2.0 * h ** 3)
        c4 = (-30.0 * delta + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h * h) / (
            2.0 * h ** 4)
        c5 = (12.0 * delta - 6.0 * (v1 + v0) * h - (a0 - a1) * h * h) / (2.0 * h ** 5)
        return np.stack([y0, v0, 0.5 * a0, c3, c4, c5], axis=-2)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See :meth:`Reference.__call__`."""
        times = self.trajectory.times
        if t <= times[0] or t >= times[-1]:
            end = 0 if t <= times[0] else -1
            return self.trajectory.positions[end], self._zeros, self._zeros  # type: ignore
        segment = self._segment  # type: ignore[attr-defined]
        i = segment[0]
        if not (0 <= i and times[i] <= t < times[i + 1]):
            i = int(np.searchsorted(times, t, side="right")) - 1
            segment[0], segment[1] = i, self._coefficients(i)
        s = float(t - times[i])
        c = segment[1]
        q = np.array([1.0, s, s * s, s ** 3, s ** 4, s ** 5]) @ c
        v = np.array([0.0, 1.0, 2.0 * s, 3.0 * s * s, 4.0 * s ** 3, 5.0 * s ** 4]) @ c
        a = np.array([0.0, 0.0, 2.0, 6.0 * s, 12.0 * s * s, 20.0 * s ** 3]) @ c
        return q, v, a

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_ref, v_ref, a_ref at many times [s] at once, each (len(times), d)."""
        knots, y = self.trajectory.times, self.trajectory.positions
        t = np.asarray(times, dtype=float)
        i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        s = np.clip(t - knots[i], 0.0, knots[i + 1] - knots[i])[:, None]
        c = self._coefficients(i)
        q = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * (c[:, 3] + s * (c[:, 4] + s * c[:, 5]))))
        v = c[:, 1] + s * (2.0 * c[:, 2] + s * (3.0 * c[:, 3] + s * (4.0 * c[:, 4]
                                                                    + s * 5.0 * c[:, 5])))
        a = 2.0 * c[:, 2] + s * (6.0 * c[:, 3] + s * (12.0 * c[:, 4] + s * 20.0 * c[:, 5]))
        before, after = t <= knots[0], t >= knots[-1]
        q[before], q[after] = y[0], y[-1]
        for values in (v, a):
            values[before | after] = 0.0
        return q, v, a

    def check_limits(self, joint_names: Sequence[str], lower: np.ndarray, upper: np.ndarray,
                     velocity: np.ndarray, dt: float, *, ranges: bool = True) -> None:
        """Refuse a trajectory the arm cannot follow, at every control period to its end.

        Args:
            joint_names: the joints, in column order.
            lower: lower position limits [rad or m] (-inf: none).
            upper: upper position limits [rad or m] (inf: none).
            velocity: velocity limits [rad/s or m/s] (inf: none).
            dt: the control period [s]: the times checked are 0, dt, ... up to the end.
            ranges: check the positions against the ranges too.

        Raises:
            ConfigError: naming the joint, the time, the value and the limit.
        """
        end = self.trajectory.end_time
        count = int(np.floor(end / dt)) + 1
        chunk = 100_000
        for start in range(0, count, chunk):
            times = np.arange(start, min(count, start + chunk)) * dt
            if start + chunk >= count:
                times = np.append(times, end)
            q, v, _ = self.sample(times)
            # (what, value, limit, how it is past, what to do), the bound included
            checks = [("speed", np.abs(v), velocity, v, velocity, "over its velocity limit",
                       "slow it down (spread the waypoints' times)")]
            if ranges:
                fix = "move the waypoints inside the range, or pass --allow-outside-limits"
                checks = [("position", q, upper, q, upper, "past its upper limit", fix),
                          ("position", -q, -lower, q, lower, "past its lower limit", fix),
                          *checks]
            for what, values, limit, shown, bound, past, fix in checks:
                over = values > limit + 1e-12 * np.abs(limit)
                if np.any(over):
                    k, j = np.argwhere(over)[0]
                    units = "rad/s or m/s" if what == "speed" else "rad or m"
                    raise ConfigError(
                        f"{self.trajectory.source}: the {what} of {joint_names[j]} on the "
                        f"interpolated curve is {shown[k, j]:.4g} [{units}] at t = "
                        f"{times[k]:.4g} s ({self.trajectory.span(times[k])}), {past} "
                        f"{bound[j]:.4g}; {fix}")

    def check_effort(self, joint_names: Sequence[str], torque: Any, effort: np.ndarray,
                     dt: float, *, samples: int = 20_000) -> None:
        """Refuse a trajectory whose accelerations the actuators cannot give.

        The torque the curve needs, inverse dynamics along it (M(q) a + C(q, v) v + G(q)
        of the model), against the effort limits: the acceleration they imply.

        Args:
            joint_names: the joints, in column order.
            torque: (q, v, a) -> the torque [N m or N] the model needs, each (n, d): one
                row per instant (:meth:`rnc.urdf.robot.Robot.inverse_dynamics`).
            effort: effort limits [N m or N] (inf: none).
            dt: the control period [s]: the curve is checked at it, or at ``samples``
                times evenly spread when that is fewer, and at every waypoint.
            samples: the most times checked (RNEA costs a few microseconds each).

        Raises:
            ConfigError: naming the joint, the time, the waypoints around it, the torque
                needed, its limit and the acceleration asked.
        """
        knots = self.trajectory.times
        count = min(samples, int(np.floor((knots[-1] - knots[0]) / dt)) + 1)
        times = np.union1d(np.linspace(knots[0], knots[-1], max(count, 2)), knots)
        q, v, a = self.sample(times)
        needed = np.asarray(torque(q, v, a), dtype=float).reshape(q.shape)
        over = np.abs(needed) > effort * (1.0 + 1e-12)
        if np.any(over):
            ratio = np.where(over, np.abs(needed) / effort, 0.0)
            k, j = (int(i) for i in np.unravel_index(int(np.argmax(ratio)), ratio.shape))
            raise ConfigError(
                f"{self.trajectory.source}: {joint_names[j]} would need {needed[k, j]:.4g} "
                f"[N m or N] at t = {times[k]:.4g} s ({self.trajectory.span(times[k])}; "
                f"acceleration {a[k, j]:.4g}, speed {v[k, j]:.4g}), over its effort limit "
                f"{effort[j]:.4g} (the model's inverse dynamics along the curve); slow it "
                "down (spread the waypoints' times)")


def check_run_fields(reference: str, trajectory: Trajectory | None,
                     given: Sequence[str]) -> None:
    """A run's reference and waypoints agree, with no pose or move time beside them.

    Args:
        reference: the run's reference, by name.
        trajectory: its waypoints, or None.
        given: which of q0, q_ref and move_time the run sets.

    Raises:
        ConfigError: a ``trajectory`` reference without waypoints, waypoints with
            another reference, or a pose or move time the waypoints give.
    """
    if (reference == TRAJECTORY) != (trajectory is not None):
        raise ConfigError("a trajectory reference needs its waypoints (trajectory=) and "
                          f"waypoints need reference='{TRAJECTORY}'; got reference "
                          f"{reference!r} and trajectory {trajectory!r}")
    if trajectory is not None and given:
        raise ConfigError(f"{', '.join(given)}: a trajectory gives them (its first and last "
                          "waypoints, its times); drop them")


def fitted(trajectory: Trajectory, robot: Robot, dt: float, effort: np.ndarray | None,
           ranges: bool = True) -> Trajectory:
    """The waypoints in the arm's joint order, once the curve through them fits its limits.

    Args:
        trajectory: the waypoints.
        robot: the arm.
        dt: the control period [s].
        effort: the effort limits in force [N m or N], None: none.
        ranges: check the joint ranges too.

    Raises:
        ConfigError: a column per joint missing, or the curve past a limit
            (:meth:`TrajectoryReference.check_limits`, :meth:`~TrajectoryReference.check_effort`).
    """
    own = trajectory.for_joints(robot.joint_names)
    limits = robot.joint_limits
    reference = TrajectoryReference(own)
    reference.check_limits(robot.joint_names, limits.lower, limits.upper, limits.velocity,
                           dt, ranges=ranges)
    if effort is not None:  # the accelerations the effort limits allow
        reference.check_effort(robot.joint_names, robot.inverse_dynamics, effort, dt)
    return own


def described(trajectory: Trajectory) -> dict[str, Any]:
    """What a run's summary says of its trajectory: its file, waypoints and end [s]."""
    return {"source": trajectory.source, "waypoints": len(trajectory.times),
            "end_time_s": trajectory.end_time}
