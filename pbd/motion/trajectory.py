"""Time along a joint path: what the arm controller tracks, for every motion of a step.

A path is a polyline in joint space: the line the scene checked. It is run with a
jerk-limited, time-optimal profile of its path parameter s (s = 0 at the first
waypoint, k at the k-th; Ruckig computes it, ~2 µs), so the arm never leaves the
polyline. Two ways to cut it into profiles:

- ``stops=True`` (a planned transfer: few waypoints, sharp corners): one profile
  per segment, the arm at rest at each corner;
- ``stops=False`` (an approach or a retreat: a straight TCP line solved every few
  millimetres, so its segments turn by tiny angles): one profile over the whole
  polyline, never stopping on the way.

A motion may also take over from one still running (:func:`taking_over`: a retreat into
the next transfer through a rounded corner): its trajectory is the running one's up to
a sample's instant, then a profile that starts from the state the arm is in there.

A profile's limits on ds/dt, d²s/dt² and d³s/dt³ are the largest that keep every joint
within its velocity, acceleration and jerk limits on every segment it covers and the
TCP within the cell's speed, acceleration and jerk limits along the path (through the
largest TCP rate per unit of s: on a straight line solved at even steps the rate is the
same everywhere, so the profile runs at the TCP's limits); then the profile is slowed in
time until the TCP's sampled motion keeps the cell's linear and angular speed and
acceleration limits (what a joint motion's turn, its centripetal part, adds).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from pbd.control.robot import RobotModel
from pbd.control.safety import SafetyLimits

SAMPLE_PERIOD = 0.002
"""Spacing of a profile's samples, s (the fastest control loop here runs at 1 kHz and
interpolates between them)."""
JERK_PER_ACCELERATION = 50.0
"""A joint's jerk limit per unit of its acceleration limit, 1/s (URDFs carry no jerk
limits): full acceleration in 20 ms, a tenth of the Panda's own (Franka publishes
7 500 rad/s³ against 15 rad/s², 500/s); the cell's TCP jerk limit binds first."""
TCP_SAMPLES_PER_S = 100
"""How often the TCP's motion is sampled to check a profile against the TCP limits, 1/s
(10 ms: a trapezoid's corners are blunted by no more than that)."""


@dataclass(frozen=True)
class Profile:
    """The path parameter s in time along a polyline of waypoints (s = i at ``points[i]``):
    a jerk-limited, time-optimal profile from rest to rest (Ruckig), kept as samples so a
    trajectory pickles to another process (the Franka backend's control law)."""

    points: np.ndarray
    """(k + 1, n) waypoints."""
    s: np.ndarray
    """s at every :data:`SAMPLE_PERIOD` from 0, the last at the end."""
    ds: np.ndarray
    """ds/dt at the same instants."""
    curve: CubicSpline | None = None
    """q(s) as a C² spline through the points (a line solved every few millimetres: its
    joint velocity then turns smoothly where a polyline's would step at every point);
    None: straight between the points."""

    @property
    def duration(self) -> float:
        return (len(self.s) - 1) * SAMPLE_PERIOD

    def slowed(self, k: float) -> Profile:
        """The same motion ``k`` times slower (k >= 1)."""
        if k <= 1.0:
            return self
        n = len(self.s) - 1
        t_old = np.arange(n + 1) * SAMPLE_PERIOD
        steps = max(1, math.ceil(n * k))
        t_new = np.linspace(0.0, t_old[-1], steps + 1)
        s, ds = np.interp(t_new, t_old, self.s), np.interp(t_new, t_old, self.ds) / k
        return Profile(self.points, s, ds, self.curve)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) at ``t`` seconds into the profile."""
        if len(self.s) < 2:
            return self.points[0].copy(), np.zeros_like(self.points[0])
        x = min(max(t / SAMPLE_PERIOD, 0.0), len(self.s) - 1.0)
        i = min(int(x), len(self.s) - 2)
        f = x - i
        s = self.s[i] + f * (self.s[i + 1] - self.s[i])
        ds = self.ds[i] + f * (self.ds[i + 1] - self.ds[i])
        q, tangent = self.at(s)
        return q, tangent * ds

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq/ds) at ``s`` along the path."""
        if self.curve is not None:
            return self.curve(s), self.curve(s, 1)
        k = min(int(s), len(self.points) - 2)
        delta = self.points[k + 1] - self.points[k]
        return self.points[k] + (s - k) * delta, delta

    def sample_index(self, t: float) -> int:
        """The sample at ``t`` seconds into the profile (a sample's instant)."""
        return min(max(round(t / SAMPLE_PERIOD), 0), len(self.s) - 1)

    def state(self, t: float) -> tuple[float, float, float]:
        """(s, ds/dt, d²s/dt²) at ``t`` seconds into the profile (a sample's instant)."""
        i = self.sample_index(t)
        lo, hi = max(i - 1, 0), min(i + 1, len(self.ds) - 1)
        dds = (self.ds[hi] - self.ds[lo]) / ((hi - lo) * SAMPLE_PERIOD) if hi > lo else 0.0
        return float(self.s[i]), float(self.ds[i]), float(dds)

    def cut(self, t: float) -> Profile:
        """The profile up to ``t`` seconds (a sample's instant): where another motion
        takes over from this one without stopping."""
        i = self.sample_index(t)
        return Profile(self.points, self.s[: i + 1], self.ds[: i + 1], self.curve)

    def path(self) -> list[np.ndarray]:
        """The waypoints the profile covers (a cut one: those before its end, and its end)."""
        end = float(self.s[-1])
        if end >= len(self.points) - 1 - 1e-9:
            return list(self.points)
        return [*self.points[: math.floor(end) + 1], self.at(end)[0]]


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions and velocities in time through a list of waypoints (and how they
    were timed, so that what is left of them can be timed again the same way)."""

    profiles: tuple[Profile, ...]
    speed: float = 1.0
    """The share of the limits it runs at."""
    stops: bool = True
    """At rest at every waypoint (a planned path), or through them (a line)."""
    landing: tuple[float, float] | None = None
    """(share of the path, speed) of a line's slowed last stretch."""

    @property
    def duration(self) -> float:
        return sum(p.duration for p in self.profiles)

    @property
    def end(self) -> np.ndarray:
        return self.profiles[-1].points[-1]

    @property
    def slows_at(self) -> float:
        """When the arm begins to slow for the end: the last instant of the last profile
        at its top speed (where a motion that takes over still has room to round a corner)."""
        last = self.profiles[-1]
        top = int(np.flatnonzero(last.ds >= 0.999 * float(np.max(last.ds)))[-1])
        return self.duration - last.duration + top * SAMPLE_PERIOD

    def then(self, other: JointTrajectory) -> JointTrajectory:
        """This trajectory, and ``other`` from where it ends, at rest there."""
        return JointTrajectory(
            self.profiles + other.profiles, other.speed, self.stops and other.stops, other.landing
        )

    def remaining(self, q: np.ndarray) -> tuple[list[list[np.ndarray]], float]:
        """The waypoints still ahead of ``q`` (an arm stopped on the way), ``q`` first, one
        list per profile still to run (a blended motion's path is its own, the arm at rest
        between two profiles), and the share of the last profile's path they hold: from
        the point of the path nearest ``q``."""
        runs = [profile.path() for profile in self.profiles]
        q = np.asarray(q, dtype=float)
        best, nearest = math.inf, (0, 0)
        for r, run in enumerate(runs):
            for i in range(len(run) - 1):
                delta = run[i + 1] - run[i]
                f = float(np.clip((q - run[i]) @ delta / max(float(delta @ delta), 1e-18), 0, 1))
                d = float(np.linalg.norm(run[i] + f * delta - q))
                if d < best:
                    best, nearest = d, (r, i)
        r, i = nearest
        ahead = [[q, *runs[r][i + 1 :]], *runs[r + 1 :]]
        last = runs[-1]
        share = (len(last) - 1 - i) / max(len(last) - 1, 1) if r == len(runs) - 1 else 1.0
        return ahead, share

    def locate(self, t: float) -> tuple[int, float]:
        """Which profile runs at ``t`` seconds from the start, and the time into it."""
        for k, profile in enumerate(self.profiles[:-1]):
            if t < profile.duration:
                return k, t
            t -= profile.duration
        return len(self.profiles) - 1, min(t, self.profiles[-1].duration)

    def instant(self, t: float) -> tuple[float, np.ndarray]:
        """The first sample's instant at or after ``t`` (where another motion can take over
        from this one) and the configuration there."""
        k, t_in = self.locate(t)
        profile = self.profiles[k]
        i = min(math.ceil(t_in / SAMPLE_PERIOD - 1e-9), len(profile.s) - 1)
        start = sum(p.duration for p in self.profiles[:k])
        return start + i * SAMPLE_PERIOD, profile.at(float(profile.s[i]))[0]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) at ``t`` seconds from the start (held at the end after it)."""
        for profile in self.profiles:
            if t < profile.duration:
                return profile.sample(t)
            t -= profile.duration
        return self.end.copy(), np.zeros_like(self.end)


def time_parameterize(
    robot: RobotModel,
    waypoints: list[np.ndarray],
    *,
    speed: float = 1.0,
    tcp_limits: SafetyLimits | None = None,
    stops: bool = True,
    landing: tuple[float, float] | None = None,
) -> JointTrajectory:
    """The trajectory through ``waypoints`` at ``speed``, a fraction of every limit (speed,
    acceleration and jerk alike: an approach at 0.3 moves at 0.3 of the speed limit and
    reaches it as briskly as 0.3 of the acceleration allows). ``tcp_limits``: the cell's
    TCP speed, acceleration and jerk limits at full speed (linear and angular).
    ``landing`` = (share, speed): the last ``share`` of the path (of its one profile,
    ``stops=False``) at no more than ``speed`` of the rest's peak."""
    points: list[np.ndarray] = []
    for q in (np.asarray(w, dtype=float) for w in waypoints):
        if not points or np.max(np.abs(q - points[-1])) > 1e-12:  # no zero-length segment
            points.append(q)
    if len(points) < 2:
        rest = Profile(np.array([points[0], points[0]]), np.zeros(1), np.zeros(1))
        return JointTrajectory((rest,))
    scale = min(max(speed, 1e-3), 1.0)
    runs = [points[i : i + 2] for i in range(len(points) - 1)] if stops else [points]
    profiles = []
    for run in runs:
        array = np.array(run)
        peak, accel, jerk = _path_limits(robot, array, scale, tcp_limits)
        profile = _profile(array, peak, accel, jerk, None if stops else landing)
        if len(array) > 2:  # through the points, smoothly (natural: unbent at both ends)
            curve = CubicSpline(np.arange(len(array)), array, bc_type="natural")
            profile = Profile(profile.points, profile.s, profile.ds, curve)
        if tcp_limits is not None:
            profile = profile.slowed(_tcp_excess(robot, profile, tcp_limits, scale))
        profiles.append(profile)
    return JointTrajectory(tuple(profiles), scale, stops, None if stops else landing)


BLEND_EXCESS = 1.02
"""A rounded corner whose sampled motion exceeds a limit by more than this factor is
timed again slower through its curve."""


def taking_over(
    robot: RobotModel,
    followed: JointTrajectory,
    at: float,
    points: list[np.ndarray],
    curve: tuple[float, float],
    *,
    speed: float,
    tcp_limits: SafetyLimits,
    then: tuple[Profile, ...] = (),
) -> JointTrajectory | None:
    """``followed`` until ``at`` seconds (a sample's instant), then on along ``points``
    without stopping: ``points[0]`` is where ``followed`` is at ``at``, ``curve`` = where
    the rounded corner between its two motions begins and ends (in points). The curve is
    run at one speed, the fastest its tightest bend allows within the TCP's acceleration
    across the path; before it the arm slows to that speed from the state ``followed``
    left it in, after it speeds up and comes to rest at the end (``then``: the profiles
    after that rest, a planned path's). None when no such timing keeps the limits (the
    arm then stops at the corner)."""
    scale = min(max(speed, 1e-3), 1.0)
    array = np.array(points)
    enters, leaves = curve
    k, t_in = followed.locate(at)
    profile = followed.profiles[k]
    s_followed, ds_followed, dds_followed = profile.state(t_in)
    q0, tangent = profile.at(s_followed)
    tcp = np.array([robot.fk(q)[:3, 3] for q in array])
    steps = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
    rate = float(np.linalg.norm((robot.jacobian(q0) @ tangent)[:3])) / max(steps[0], 1e-9)
    ds0, dds0 = ds_followed * rate, dds_followed * rate  # in units of the new path
    length = float(len(array) - 1)
    bounds = (0.0, enters, leaves, length)
    before, within, after = (  # each stretch at its own limits: only one may turn the tool
        _path_limits(
            robot,
            array[math.floor(a) : max(math.ceil(b), math.floor(a) + 1) + 1],
            scale,
            tcp_limits,
        )
        for a, b in itertools.pairwise(bounds)
    )
    v_curve = min(before[0], within[0], after[0], _curve_speed(tcp, curve, tcp_limits, scale))
    spline = CubicSpline(np.arange(len(array)), array, bc_type="natural")
    for _ in range(6):
        try:
            pieces = [
                _ruckig(0.0, ds0, enters, v_curve, *before, a0=dds0),
                _ruckig(enters, v_curve, leaves, v_curve, v_curve, *within[1:]),
                _ruckig(leaves, v_curve, length, 0.0, *after),
            ]
        except ValueError:
            return None
        s, ds = _sampled(pieces, 0.0, ds0)
        s[-1], ds[-1] = length, 0.0
        if np.any(np.diff(s) < -1e-9):  # it could not slow in time: it would go back
            return None
        timed = Profile(array, s, ds, spline)
        excess = _excess_by_piece(robot, timed, pieces, tcp_limits, scale)
        if max(excess) <= BLEND_EXCESS:
            kept = (*followed.profiles[:k], profile.cut(t_in))
            return JointTrajectory((*kept, timed, *then), scale, False, None)
        # what a joint motion's turn adds (its centripetal part) slows its own stretch
        before, after = _slower(before, excess[0]), _slower(after, excess[2])
        v_curve = min(v_curve / excess[1], before[0], after[0])
    return None


def _excess_by_piece(
    robot: RobotModel, profile: Profile, pieces, limits: SafetyLimits, scale: float
) -> list[float]:
    """How many times slower each piece's stretch of ``profile`` would have to run to keep
    the TCP's and the joints' limits (1 for a piece too short to sample)."""
    ends = np.concatenate([[0.0], np.cumsum([piece.duration for piece in pieces])])
    excess = []
    for t0, t1 in itertools.pairwise(ends):
        i0, i1 = profile.sample_index(t0), profile.sample_index(t1)
        if i1 - i0 < 2:
            excess.append(1.0)
            continue
        part = Profile(
            profile.points, profile.s[i0 : i1 + 1], profile.ds[i0 : i1 + 1], profile.curve
        )
        excess.append(
            max(_tcp_excess(robot, part, limits, scale), _joint_excess(robot, part, scale))
        )
    return excess


def _slower(limits: tuple[float, float, float], k: float) -> tuple[float, float, float]:
    """Path limits (rate, its acceleration, its jerk) for the same motion ``k`` times slower."""
    if k <= BLEND_EXCESS:
        return limits
    peak, accel, jerk = limits
    return peak / k, accel / k**2, jerk / k**3


def _curve_speed(
    tcp: np.ndarray, curve: tuple[float, float], limits: SafetyLimits, scale: float
) -> float:
    """The rate of the path parameter (points per second) at which the TCP's positions
    ``tcp`` keep the acceleration limit across the path in the curve: v² times the
    tightest bend (the turn between two steps over their length)."""
    lo, hi = max(math.floor(curve[0]), 1), min(math.ceil(curve[1]), len(tcp) - 2)
    steps = np.diff(tcp, axis=0)
    lengths = np.maximum(np.linalg.norm(steps, axis=1), 1e-12)
    bend, mean = 0.0, float(np.mean(lengths[lo - 1 : hi + 1]))
    for i in range(lo, hi + 1):
        cos = float(steps[i - 1] @ steps[i]) / (lengths[i - 1] * lengths[i])
        bend = max(
            bend, math.acos(min(max(cos, -1.0), 1.0)) / (0.5 * (lengths[i - 1] + lengths[i]))
        )
    if bend <= 0.0:
        return math.inf
    return math.sqrt(limits.max_linear_accel * scale / bend) / mean


def _joint_excess(robot: RobotModel, profile: Profile, scale: float) -> float:
    """How many times slower ``profile`` would have to run for every joint to keep
    ``scale`` of its velocity and acceleration limits (sampled as the TCP is)."""
    n = max(8, int(profile.duration * TCP_SAMPLES_PER_S))
    dt = profile.duration / n
    q = np.array([profile.sample(i * dt)[0] for i in range(n + 1)])
    velocity = np.diff(q, axis=0) / dt
    ratios = [float(np.max(np.abs(velocity) / (robot.v_max * scale)))]
    if n >= 2:
        accel = np.abs(np.diff(velocity, axis=0)) / dt
        ratios.append(math.sqrt(float(np.max(accel / (robot.a_max * scale)))))
    return max(1.0, *ratios)


def _path_limits(
    robot: RobotModel, points: np.ndarray, scale: float, tcp_limits: SafetyLimits | None
) -> tuple[float, float, float]:
    """The largest ds/dt, d²s/dt² and d³s/dt³ along the polyline ``points`` (s = i at
    ``points[i]``) that keep every joint within ``scale`` of its limits on every segment
    and the TCP within ``scale`` of the cell's limits, tangentially."""
    deltas = np.maximum(np.abs(np.diff(points, axis=0)), 1e-12)
    peak = float(np.min(robot.v_max * scale / deltas))
    accel = float(np.min(robot.a_max * scale / deltas))
    jerk = float(np.min(robot.a_max * JERK_PER_ACCELERATION * scale / deltas))
    if tcp_limits is not None:
        linear, angular = _tcp_rates(robot, points)
        peak = min(
            peak,
            tcp_limits.max_linear_speed * scale / linear,
            tcp_limits.max_angular_speed * scale / angular,
        )
        accel = min(
            accel,
            tcp_limits.max_linear_accel * scale / linear,
            tcp_limits.max_angular_accel * scale / angular,
        )
        jerk = min(jerk, tcp_limits.max_linear_jerk * scale / linear)
    return peak, accel, jerk


def _profile(
    points: np.ndarray,
    peak: float,
    accel: float,
    jerk: float,
    landing: tuple[float, float] | None = None,
) -> Profile:
    """The time-optimal profile of s from 0 to the polyline's end within the three limits;
    with ``landing`` = (share, speed), its last ``share`` of the path at no more than
    ``speed`` times the peak (the last millimetres before a contact)."""
    length = float(len(points) - 1)
    if landing is None or not 0.0 < landing[0] < 1.0:
        pieces = [_ruckig(0.0, 0.0, length, 0.0, peak, accel, jerk)]
    else:
        share, slow = landing
        at, v_land = length * (1.0 - share), peak * min(max(slow, 1e-3), 1.0)
        pieces = [
            _ruckig(0.0, 0.0, at, v_land, peak, accel, jerk),
            _ruckig(at, v_land, length, 0.0, v_land, accel, jerk),
        ]
    s, ds = _sampled(pieces, 0.0, 0.0)
    s[-1], ds[-1] = length, 0.0
    return Profile(points, s, ds)


def _sampled(pieces, s0: float, ds0: float) -> tuple[np.ndarray, np.ndarray]:
    """(s, ds/dt) every :data:`SAMPLE_PERIOD` through Ruckig's ``pieces`` one after the
    other in continuous time, from (``s0``, ``ds0``); the last sample at the end (the
    whole rounded up to a sample)."""
    ends = np.cumsum([piece.duration for piece in pieces])
    n = max(1, math.ceil(ends[-1] / SAMPLE_PERIOD - 1e-9))
    s, ds = [s0], [ds0]
    for t in np.minimum(np.arange(1, n + 1) * SAMPLE_PERIOD, ends[-1]):
        k = min(int(np.searchsorted(ends, t)), len(pieces) - 1)
        position, velocity, _ = pieces[k].at_time(float(t - (ends[k] - pieces[k].duration)))
        s.append(position[0])
        ds.append(velocity[0])
    return np.array(s), np.array(ds)


def _ruckig(
    s0: float,
    v0: float,
    s1: float,
    v1: float,
    peak: float,
    accel: float,
    jerk: float,
    a0: float = 0.0,
):
    """Ruckig's time-optimal 1-DoF motion from (s0, v0, a0) to (s1, v1) within the limits."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    given = InputParameter(1)
    given.current_position, given.current_velocity = [s0], [v0]
    given.current_acceleration = [a0]
    given.target_position, given.target_velocity = [s1], [v1]
    given.max_velocity, given.max_acceleration, given.max_jerk = [peak], [accel], [jerk]
    found = Trajectory(1)
    if Ruckig(1).calculate(given, found) not in (Result.Working, Result.Finished):
        raise ValueError(
            f"no profile from {s0:g} to {s1:g} of the path within {peak:g}, {accel:g}, {jerk:g}"
        )
    return found


def _tcp_rates(robot: RobotModel, points: np.ndarray) -> tuple[float, float]:
    """The largest TCP linear (m) and angular (rad) speed per unit of ds/dt along the
    polyline (never below 0.1 mm, 1 mrad): a limit on ds/dt from a TCP limit holds
    everywhere on the path, and along a straight line solved at even steps the rate is
    the same everywhere, so the profile meets the TCP's limits without slowing."""
    linear, angular = 1e-4, 1e-3
    for start, end in itertools.pairwise(points):
        for q in (start, end):
            twist = robot.jacobian(q) @ (end - start)
            linear = max(linear, float(np.linalg.norm(twist[:3])))
            angular = max(angular, float(np.linalg.norm(twist[3:])))
    return linear, angular


def _tcp_excess(robot: RobotModel, profile: Profile, limits: SafetyLimits, scale: float) -> float:
    """How many times slower ``profile`` must run for the TCP to keep ``limits`` (scaled
    by ``scale``): the TCP's motion sampled at
    :data:`TCP_SAMPLES_PER_S` and differentiated, so the turn of a joint motion (its
    centripetal part) counts too. Slowing a profile k times divides its speeds by k and
    its accelerations by k²."""
    n = max(8, int(profile.duration * TCP_SAMPLES_PER_S))
    dt = profile.duration / n
    poses = [robot.fk(profile.sample(i * dt)[0]) for i in range(n + 1)]
    positions = np.array([p[:3, 3] for p in poses])
    velocity = np.diff(positions, axis=0) / dt
    rotations = np.array([p[:3, :3] for p in poses])
    spin = _rotation_vectors(np.einsum("nji,njk->nik", rotations[:-1], rotations[1:])) / dt
    ratios = [
        np.max(np.linalg.norm(velocity, axis=1)) / (limits.max_linear_speed * scale),
        np.max(np.linalg.norm(spin, axis=1)) / (limits.max_angular_speed * scale),
    ]
    if n >= 2:
        accel = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / dt
        angular = np.linalg.norm(np.diff(spin, axis=0), axis=1) / dt
        ratios.append(math.sqrt(np.max(accel) / (limits.max_linear_accel * scale)))
        ratios.append(math.sqrt(np.max(angular) / (limits.max_angular_accel * scale)))
    return max(1.0, *ratios)


def _rotation_vectors(rotations: np.ndarray) -> np.ndarray:
    """The axis times the angle of each small rotation of an (n, 3, 3) stack."""
    cos = np.clip((np.trace(rotations, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    skew = np.stack(
        [
            rotations[:, 2, 1] - rotations[:, 1, 2],
            rotations[:, 0, 2] - rotations[:, 2, 0],
            rotations[:, 1, 0] - rotations[:, 0, 1],
        ],
        axis=1,
    )
    sin = np.sin(angle)
    factor = np.where(sin > 1e-12, angle / (2.0 * np.where(sin > 1e-12, sin, 1.0)), 0.5)
    return skew * factor[:, None]
