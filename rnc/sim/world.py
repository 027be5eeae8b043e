"""World: N simulated arms of one robot, stepped together (the plant of every loop).

One closed loop and a batch of them step the same :class:`World`: N >= 1 arms with their
own state, torque noise, payload changes, conditions (:mod:`rnc.sim.conditions`) and
actuator limits, sharing the robot, the control period and the integrator. Each period the
actuators turn the command into the torque applied (:mod:`rnc.sim.actuators`: delay,
saturation, bandwidth), the noise adds to it, joint friction acts, and every arm advances
by Pinocchio's ABA under a zero-order hold; the sensors (:mod:`rnc.sim.sensors`) give the
controller what it reads of the new state.

Friction, stable at any period and without chatter:

- viscous B, implicit: (M + A) (v_(k+1) - v_k) / h = tau - c - B v_(k+1), solved by ABA with
  the rotor inertia A raised by h B and the torque tau - B v_k (the way MuJoCo integrates
  joint damping);
- Coulomb F_c with stiction: the friction torques that stop the joints within the step
  where F_c can, solved jointly for coupled joints (:func:`coulomb`), then
  a = a_free + M^-1 f: a joint sticks while the rest of its torques stay within F_c, else
  slides against F_c; exact for one joint (it stops at rest, the linear decay of a free
  joint is F_c / I).

Positions are one per joint (:mod:`rnc.urdf.coordinates`), a continuous joint's as its
unwrapped angle. The world also holds Pinocchio's configuration, which ABA reads: a
continuous joint's point (cos, sin) of the unit circle, integrated on the circle
(:meth:`~rnc.urdf.coordinates.JointCoordinates.integrate`, Pinocchio's ``integrate``),
while its angle advances by the same tangent step, so it stays continuous across pi and
every log, metric and controller keeps one column per joint. Without continuous joints
the configuration is the positions themselves, and integration the addition it always
was.

ABA runs in Pinocchio's WORLD convention for every N: ``abaInParallel`` computes it so, and
``aba`` (LOCAL by default) differs from it in the last bits (1e-14 on UR5), which would make
a batch member and the same single run part ways. One arm calls ``aba`` itself (cheaper
than a pool call); more go through one ``ModelPool`` per model variant (payload, rotor
inertia).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._platform import available_cores
from ..exceptions import ConfigError
from ..urdf.robot import Robot
from .actuators import Actuators
from .conditions import Conditions, robot_friction
from .disturbances import NOISE_BLOCK, LoadChange, LoadSchedule, TorqueNoise
from .sensors import Sensors

#: Pinocchio's frame convention of the plant's ABA (see the module docstring).
ABA_CONVENTION = pin.Convention.WORLD

Payload = tuple[tuple[str, float], ...]


class World:
    """N arms of one robot: their state, disturbances, conditions and actuators, and their step.

    Args:
        robot: the arm (its gravity is the world's).
        dt: control period [s].
        q0: initial positions, (N, d) [rad].
        v0: initial velocities, (N, d) [rad/s]; None: at rest.
        effort_limit: each arm's actuator torque limits, (N, d) [N m] (inf: none).
        noise: each arm's torque noise (None: none).
        load_changes: each arm's link-mass changes.
        conditions: each arm's conditions (None: :class:`Conditions`' defaults: the
            URDF's joint dynamics, nothing else).
        substeps: physics steps per period, the torque held over them.
        integrator: ``semi_implicit_euler`` or ``rk4`` (which takes viscous friction
            explicitly and no Coulomb friction).
        threads: threads of the parallel ABA, or None: timed as the world steps.

    Attributes:
        q: positions now, (N, d) [rad]; a continuous joint's unwrapped angle.
        configuration: Pinocchio's configuration now, (N, nq) (``q`` itself without
            continuous joints).
        on_circle: the arm has continuous joints (``configuration`` is not ``q``).
        v: velocities now, (N, d) [rad/s].
        steps: control periods simulated.
        applied: torque the actuators applied over the last period, (N, d) [N m].
        disturbance: noise torque added over the last period, (N, d) [N m].
        friction: torque the joints' friction exerted over the last period, (N, d) [N m].
        acceleration: accelerations over the last period's first sub-step, (N, d) [rad/s^2].
        variant: the model variant in force for each arm, (N,) (:meth:`robot_of`).
    """

    def __init__(self, robot: Robot, dt: float, q0: np.ndarray, *,
                 v0: np.ndarray | None = None, effort_limit: np.ndarray | None = None,
                 noise: Sequence[TorqueNoise | None] | None = None,
                 load_changes: Sequence[Sequence[LoadChange]] | None = None,
                 conditions: Sequence[Conditions] | None = None,
                 substeps: int = 1, integrator: str = "semi_implicit_euler",
                 threads: int | None = None) -> None:
        self.robot = robot
        self.model = robot.model
        self.dt, self.substeps, self.integrator = dt, substeps, integrator
        self.coordinates = robot.coordinates
        self.on_circle = not self.coordinates.identity  # read every step: kept at hand
        self.q = np.array(q0, dtype=float)
        self.configuration = self.coordinates.configuration(self.q)
        size, d = self.q.shape
        self.size = size
        self.v = np.zeros_like(self.q) if v0 is None else np.array(v0, dtype=float)
        self.effort = (np.full((size, d), np.inf) if effort_limit is None
                       else np.array(np.broadcast_to(effort_limit, (size, d)), dtype=float))
        conditions = list(conditions or [Conditions()] * size)
        pairs = [robot_friction(c, robot) for c in conditions]
        self.viscous = np.array([p[0] for p in pairs])
        self.coulomb = np.array([p[1] for p in pairs])
        # Asked at every sub-step: decided once.
        self._viscous, self._coulomb = bool(self.viscous.any()), bool(self.coulomb.any())
        if integrator == "rk4" and self._coulomb:
            raise ConfigError("Coulomb friction needs the semi_implicit_euler integrator "
                              "(its stiction is written for it); give --friction none or "
                              "a viscous one only, or --integrator semi_implicit_euler")
        h = dt / substeps
        # Implicit viscous friction: ABA with the rotor inertia raised by h B (see above).
        implicit = 0.0 if integrator == "rk4" else h
        armature = np.array([c.per_joint("armature", d) for c in conditions])
        self.steps = 0
        self.actuators = Actuators(self.effort, np.array([c.delay for c in conditions]),
                                   np.array([c.torque_bandwidth for c in conditions]), dt)
        self.applied = self.actuators.applied
        self.acceleration = np.zeros_like(self.q)
        self.friction = np.zeros_like(self.q)
        self.payloads = _Payloads(robot, load_changes or [()] * size, threads,
                                  armature, armature + implicit * self.viscous)
        self.noise = _Noise(noise or [None] * size, d)
        self.disturbance = self.noise.zeros
        self.sensors = Sensors(conditions, robot.revolute, dt)
        self.sensors.observe(self.q, self.v, self.applied)

    @property
    def t(self) -> float:
        """Time now [s]."""
        return self.steps * self.dt

    @property
    def variant(self) -> np.ndarray:
        """See the class."""
        return self.payloads.key

    def robot_of(self, variant: int) -> Robot:
        """The robot of a model variant (its payload and rotor inertia)."""
        return self.payloads.robots[variant]

    def place(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arms at (q, v), (N, d), settled there.

        No torque in the drives' lines, the sensors' history that of a long rest; time,
        payload and the noise streams go on.
        """
        self.q, self.v = np.array(q, dtype=float), np.array(v, dtype=float)
        self.configuration = self.coordinates.configuration(self.q)
        self.actuators.settle()
        self.applied = self.actuators.applied
        self.sensors.settle()
        self.sensors.observe(self.q, self.v, self.applied)

    def measure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the controllers read now: positions, velocities, the drives' reports.

        The report is the torque applied over the previous period (zero before the
        first), as the sensors deliver it.
        """
        return self.sensors.read()

    def step(self, command: np.ndarray, frozen: np.ndarray | None = None) -> None:
        """Advance one period with the commanded torques, (N, d) [N m].

        Args:
            command: the controllers' commands.
            frozen: arms that keep their state (stopped members of a batch), or None.
        """
        self.payloads.update(self.steps, self.dt)
        applied = self.applied = self.actuators.apply(command)
        self.disturbance = self.noise.next()
        total = applied + self.disturbance if self.noise.any else applied
        q, v, configuration = self.q, self.v, self.configuration
        h = self.dt / self.substeps
        for i in range(self.substeps):
            if self.integrator == "rk4":
                a, step, v = self._rk4(configuration, v, total - self.viscous * v, h)
                friction_torque = -self.viscous * v
            else:
                a, friction_torque = self._accelerate(configuration, v, total, h)
                v = v + h * a
                step = h * v
            q = q + step
            # Without continuous joints the configuration is q: integration is addition.
            configuration = (self.coordinates.integrate(configuration, step)
                             if self.on_circle else q)
            if i == 0:
                self.acceleration, self.friction = a, friction_torque
        if frozen is None:
            self.q, self.v, self.configuration = q, v, configuration
        else:
            moving = ~frozen[:, None]
            self.q, self.v = np.where(moving, q, self.q), np.where(moving, v, self.v)
            self.configuration = (np.where(moving, configuration, self.configuration)
                                  if self.on_circle else self.q)
        self.steps += 1
        self.sensors.observe(self.q, self.v, self.applied)

    def _accelerate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
                    ) -> tuple[np.ndarray, np.ndarray]:
        """One sub-step's accelerations with friction, and the friction torque [N m].

        ``q`` is Pinocchio's configuration, (N, nq).
        """
        if not self._viscous and not self._coulomb:
            return self.payloads.aba(q, v, tau), self.friction
        a = self.payloads.aba(q, v, tau - self.viscous * v)
        stick: np.ndarray | float = 0.0
        if self._coulomb:
            a, stick = coulomb(self.payloads.inverse_inertia(q), v, a, h, self.coulomb)
        # What friction exerted: implicit viscous on v_(k+1), and the Coulomb torque.
        return a, stick - self.viscous * (v + h * a)

    def _rk4(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One classical Runge-Kutta step: (acceleration at its start, the step of q, v).

        ``q`` is Pinocchio's configuration, (N, nq); its stages move on the circle for a
        continuous joint (:meth:`JointCoordinates.integrate`), and the step returned is
        the tangent one, (N, d).
        """
        aba, move = self.payloads.aba, self.coordinates.integrate
        a1 = aba(q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = aba(move(q, 0.5 * h * v), v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = aba(move(q, 0.5 * h * v2), v3, tau)
        v4 = v + h * a3
        a4 = aba(move(q, h * v3), v4, tau)
        return (a1, h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
                v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4))

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, variant: np.ndarray
             ) -> np.ndarray:
        """RNEA of every row, each with its variant's true model, (rows, d) [N m].

        ``rneaInParallel`` over the rows of each variant: row by row the torques of
        ``rnea``, bit for bit. The model is the arm's (payload, rotor inertia), without
        the implicit friction's share of the inertia. ``q`` are positions (rows, d),
        converted to Pinocchio's configuration here.
        """
        return self.payloads.rnea(self.coordinates.configuration(q), v, a, variant)

    def gravity_torque(self, q: np.ndarray, arm: int = 0) -> np.ndarray:
        """G(q) of arm ``arm`` with the payload in force now [N m]."""
        return self.robot_of(int(self.variant[arm])).gravity_torque(q)


def coulomb(inverse: np.ndarray, v: np.ndarray, a: np.ndarray, h: float,
            limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coulomb friction with stiction over one step: (accelerations, friction torques).

    The friction torques f, |f_j| <= F_j, that leave each joint at rest at the step's end
    where they can (v_(k+1),j = 0 while |f_j| < F_j, else sliding against F_j): the box-
    constrained minimum of the kinetic energy at v_(k+1) = v_k + h (a + M^-1 f), the
    maximum-dissipation friction MuJoCo and Bullet solve. A sweep of projected
    Gauss-Seidel (each joint's update is the torque that stops it alone, clipped) finds
    which joints stick; the sticking joints' torques are then solved exactly given the
    sliding ones and Coulomb's conditions checked; where they fail, the next round sweeps
    from those torques clipped, for at most :data:`STICTION_ROUNDS` rounds, the last
    ending on a sweep. One sweep alone is exact for one joint, but lets a joint its own
    friction holds creep through the others' torques.

    Args:
        inverse: M^-1 of each arm, (N, d, d) [1/(kg m^2)].
        v: velocities, (N, d) [rad/s].
        a: accelerations without Coulomb friction, (N, d) [rad/s^2].
        h: the step [s].
        limit: F_c per joint, (N, d) [N m].
    """
    limit = np.broadcast_to(limit, v.shape)
    start = v + h * a  # v_(k+1) without Coulomb friction
    torque = np.zeros_like(start)
    rubbing = limit > 0
    for _ in range(STICTION_ROUNDS):
        _sweeps(inverse, start, torque, limit, h, STICTION_SWEEPS)
        if _optimal(torque, start, inverse, limit, h, rubbing):
            break  # one joint, or joints that do not push each other
        exact = _stuck_solve(inverse, start, torque, limit, h, rubbing)
        if _optimal(exact, start, inverse, limit, h, rubbing):
            torque = exact
            break
        torque = np.clip(exact, -limit, limit)
    else:
        _sweeps(inverse, start, torque, limit, h, STICTION_SWEEPS)
    return a + np.matmul(inverse, torque[..., None])[..., 0], torque


#: Projected Gauss-Seidel sweeps before each exact solve of the stiction (:func:`coulomb`).
STICTION_SWEEPS = 1
#: Rounds of sweeps and exact solve at most (at most 4 were needed on TALOS's 32 joints).
STICTION_ROUNDS = 20


def _sweeps(inverse: np.ndarray, start: np.ndarray, torque: np.ndarray, limit: np.ndarray,
            h: float, count: int) -> None:
    """``count`` projected Gauss-Seidel sweeps over the joints with friction, in place."""
    diagonal = np.diagonal(inverse, axis1=1, axis2=2)
    after = start + h * np.matmul(inverse, torque[..., None])[..., 0]
    for _ in range(count):
        for j in np.flatnonzero(limit.any(axis=0)):
            new = np.clip(torque[:, j] - after[:, j] / (h * diagonal[:, j]),
                          -limit[:, j], limit[:, j])
            after += h * inverse[:, :, j] * (new - torque[:, j])[:, None]
            torque[:, j] = new


def _stuck_solve(inverse: np.ndarray, start: np.ndarray, torque: np.ndarray,
                 limit: np.ndarray, h: float, rubbing: np.ndarray) -> np.ndarray:
    """The torques that stop the joints inside their limits exactly, the rest as given."""
    stuck = rubbing & (np.abs(torque) < limit)
    exact = torque.copy()
    patterns, which = np.unique(stuck, axis=0, return_inverse=True)
    for k, pattern in enumerate(patterns):
        arms = np.flatnonzero(which.ravel() == k)
        if not pattern.any():
            continue
        rest = np.where(pattern, 0.0, torque[arms])
        free = start[arms] + h * np.matmul(inverse[arms], rest[..., None])[..., 0]
        block = inverse[arms][:, pattern][:, :, pattern]
        exact[np.ix_(arms, np.flatnonzero(pattern))] = -np.linalg.solve(
            block, free[:, pattern][..., None])[..., 0] / h
    return exact


def _optimal(torque: np.ndarray, start: np.ndarray, inverse: np.ndarray, limit: np.ndarray,
             h: float, rubbing: np.ndarray) -> bool:
    """Whether the torques are Coulomb's: stopping the joint within F_c, or against its slide."""
    after = start + h * np.matmul(inverse, torque[..., None])[..., 0]
    tolerance = _STILL * (np.abs(start).max() + 1e-300)
    at_limit = np.abs(torque) >= limit * (1.0 - 1e-12)
    fits = np.where(at_limit, (np.abs(torque) <= limit * (1.0 + 1e-12))
                    & (torque * after <= tolerance * limit), np.abs(after) <= tolerance)
    return bool(np.all(~rubbing | fits))


#: A stuck joint's velocity after the step may be this share of the step's largest
#: velocity without friction (round-off of the exact solve).
_STILL = 1e-9


class _Payloads:
    """Each arm's model in force, and one robot, model and pool per variant.

    A variant is a payload (the link masses changed so far) and a rotor inertia; ABA and
    M^-1 use its dynamics model, whose rotor inertia also holds the implicit viscous
    friction's h B; RNEA and G use its true model.
    """

    def __init__(self, robot: Robot, changes: Sequence[Sequence[LoadChange]],
                 threads: int | None, armature: np.ndarray, dynamics: np.ndarray) -> None:
        self.base = robot
        size = len(changes)
        self.threads = _Threads(threads, size)
        self.armature, self.dynamics = armature, dynamics
        self.variants: list[tuple[Payload, tuple[float, ...], tuple[float, ...]]] = []
        self.robots: list[Robot] = []
        self._models: list[pin.Model] = []  # the dynamics models
        self._pools: dict[tuple[int, bool], Any] = {}
        self._datas: dict[int, Any] = {}
        for change in (c for arm in changes for c in arm):
            # Fail now, not mid-run: an unknown link, or one whose inertia cannot scale.
            robot.copy().set_link_mass(change.link, change.mass)
        self.schedules = [LoadSchedule(c) for c in changes]
        #: per arm, (step index, link, mass) of every load change applied so far
        self.applied: list[list[tuple[int, str, float]]] = [[] for _ in range(size)]
        self.payload: list[Payload] = [() for _ in range(size)]
        self.key = np.array([self._variant(b) for b in range(size)])
        self.kinds = sorted({int(k) for k in self.key})
        self.next_change = min(s.next_time for s in self.schedules)

    def _variant(self, arm: int) -> int:
        key = (self.payload[arm], tuple(self.armature[arm]), tuple(self.dynamics[arm]))
        if key not in self.variants:
            payload, armature, dynamics = key
            plain = not payload and not any(armature)
            robot = self.base if plain else self.base.copy()
            for link, mass in payload:
                robot.set_link_mass(link, mass)
            if any(armature):
                robot.model.armature = np.asarray(robot.model.armature) + armature
            model = robot.model
            if dynamics != armature:
                model = pin.Model(robot.model)
                model.armature = np.asarray(self.base.model.armature) + dynamics
            self.variants.append(key)
            self.robots.append(robot)
            self._models.append(model)
        return self.variants.index(key)

    def update(self, step: int, dt: float) -> None:
        """Apply the load changes that act from period ``step`` (period ``dt`` [s])."""
        t = step * dt
        if t + 1e-9 * dt < self.next_change:
            return
        for b, schedule in enumerate(self.schedules):
            for change in schedule.due(t, dt):
                self.applied[b].append((step, change.link, change.mass))
                self.payload[b] = (*[p for p in self.payload[b] if p[0] != change.link],
                                   (change.link, change.mass))
                self.key[b] = self._variant(b)
        self.kinds = sorted({int(k) for k in self.key})
        self.next_change = min(s.next_time for s in self.schedules)

    def _pool(self, kind: int, dynamics: bool) -> Any:
        if (kind, dynamics) not in self._pools:
            model = self._models[kind] if dynamics else self.robots[kind].model
            self._pools[kind, dynamics] = pin.ModelPool(model, self.threads.most)
        return self._pools[kind, dynamics]

    def data(self, kind: int) -> Any:
        """A Pinocchio data of a variant's dynamics model (one per variant, reused)."""
        if kind not in self._datas:
            self._datas[kind] = self._models[kind].createData()
        return self._datas[kind]

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ABA of every arm with its variant, (N, d) [rad/s^2]; ``q``: configurations."""
        if len(q) == 1:
            kind = self.kinds[0]
            return pin.aba(self._models[kind], self.data(kind), q[0], v[0], tau[0],
                           ABA_CONVENTION)[None].copy()
        out = np.empty_like(v)  # C order: .T is the (d, N) block Pinocchio writes
        self.threads.run(self._parallel, q, v, tau, out)
        return out

    def inverse_inertia(self, q: np.ndarray) -> np.ndarray:
        """M^-1 of every arm with its variant (its rotor inertia included), (N, d, d).

        ``q``: Pinocchio's configurations, (N, nq).
        """
        d = self.base.nv
        out = np.empty((len(q), d, d))
        for b, kind in enumerate(self.key):
            upper = pin.computeMinverse(self._models[kind], self.data(int(kind)), q[b])
            out[b] = np.triu(upper) + np.triu(upper, 1).T
        return out

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, key: np.ndarray
             ) -> np.ndarray:
        """RNEA of rows (configurations (rows, nq)), each with its variant's true model [N m]."""
        q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
        out = np.empty_like(v)
        for kind in np.unique(key):
            rows = key == kind
            pool = self._pool(int(kind), False)
            if rows.all():
                pin.rneaInParallel(1, pool, q.T, v.T, a.T, out.T)
            else:
                out[rows] = pin.rneaInParallel(1, pool, *(
                    np.asfortranarray(x[rows].T) for x in (q, v, a))).T
        return out

    def _parallel(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray,
                  threads: int) -> np.ndarray:
        """ABA in parallel (``abaInParallel``) per variant, into ``out``.

        Batches are N x d in C order, so their transposes are the d x N column-major
        blocks Pinocchio reads and writes without copies.
        """
        kinds = self.kinds
        if len(kinds) == 1:
            pin.abaInParallel(threads, self._pool(kinds[0], True), q.T, v.T, tau.T, out.T)
            return out
        for kind in kinds:
            rows = np.flatnonzero(self.key == kind)
            out[rows] = pin.abaInParallel(threads, self._pool(kind, True), *(
                np.asfortranarray(x[rows].T) for x in (q, v, tau))).T
        return out


class _Threads:
    """How many threads run Pinocchio's parallel ABA: given, or chosen by timing it.

    On a loaded machine the cores this process may use are not all free, and a parallel
    call waits for its slowest thread: Panda's batch of 100 varied from 4.9 to 71 us per
    arm-step with 2 threads on 2 cores, and UR5's of 1000 ran ABA at 6.1 us per arm with
    2 threads against 1.5 us with 1 while another process kept a core busy. Chosen, each
    candidate (1 thread, and every core) is timed over PROBE calls every EVERY calls, and
    the fastest in total runs until the next probe (the total, not the best call: under
    load a few calls of two threads are lucky, most are not). The results do not depend
    on it: each arm's ABA is computed alone.
    """

    PROBE = 16
    EVERY = 2048

    def __init__(self, threads: int | None, size: int) -> None:
        if threads is not None:
            self.choices: tuple[int, ...] = (max(1, int(threads)),)
        else:
            self.choices = tuple(sorted({1, max(1, min(available_cores(), size))}))
        self.most = max(self.choices)
        self.now = self.most
        self.calls = 0
        self.spent: dict[int, float] = {}

    def run(self, function: Any, *args: Any) -> Any:
        """``function(*args, threads)``, with the threads of now (timed while probing)."""
        if len(self.choices) == 1:
            return function(*args, self.now)
        phase = self.calls % self.EVERY
        self.calls += 1
        probing = len(self.choices) * self.PROBE
        if phase >= probing:
            return function(*args, self.now)
        threads = self.choices[phase // self.PROBE]
        start = time.perf_counter()
        result = function(*args, threads)
        spent = time.perf_counter() - start
        self.spent[threads] = self.spent.get(threads, 0.0) + spent
        if phase == probing - 1:
            self.now = min(self.spent, key=self.spent.__getitem__)
            self.spent = {}
        return result


class _Noise:
    """Each arm's torque noise, drawn NOISE_BLOCK periods at a time from its own stream.

    A block is the same stream as one draw per period, without a generator call per
    period; arms without noise get zeros.
    """

    def __init__(self, noises: Sequence[TorqueNoise | None], d: int) -> None:
        self.noises = [n for n in noises]
        self.generators = [None if n is None else n.generator() for n in noises]
        self.noisy = [b for b, n in enumerate(noises)
                      if n is not None and np.any(np.asarray(n.amplitude) != 0)]
        self.any = bool(self.noisy)
        self.zeros = np.zeros((len(noises), d))
        self.zeros.flags.writeable = False
        self.block = np.zeros((NOISE_BLOCK, len(noises), d)) if self.any else None
        self.at = NOISE_BLOCK

    def next(self) -> np.ndarray:
        """The next period's draws, (N, d) [N m] (read-only)."""
        if self.block is None:
            return self.zeros
        if self.at == NOISE_BLOCK:
            for b in self.noisy:
                noise, generator = self.noises[b], self.generators[b]
                assert noise is not None and generator is not None  # noisy arms have both
                self.block[:, b] = noise.sample(generator, (NOISE_BLOCK, self.block.shape[2]))
            self.at = 0
        row = self.block[self.at]
        self.at += 1
        return row


def check_states(values: ArrayLike, size: int, d: int, name: str, joints: Sequence[str]
                 ) -> np.ndarray:
    """``values`` as (size, d) finite floats.

    Raises:
        ConfigError: naming the array, the joints and what was given.
    """
    array = np.asarray(values, dtype=float)
    if array.shape == (d,):
        array = np.broadcast_to(array, (size, d))
    if array.shape != (size, d) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be {d} finite numbers for joints {list(joints)}"
                          f"{' (per arm)' if size > 1 else ''}, got {values!r}")
    return np.array(array)
