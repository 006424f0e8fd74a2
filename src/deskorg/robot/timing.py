"""Time parameterisation of validated joint paths within the real Panda's velocity, acceleration and jerk limits.

A simulated move is a list of joint targets, one per control tick (:mod:`deskorg.robot.steps`), played by
position servos; the real arm needs a trajectory that never exceeds the datasheet's limits
(:data:`deskorg.robot.franka.VELOCITY`, ``ACCELERATION``, ``JERK``).  :func:`retime` keeps each move's *path*
(the geometry that was collision-checked) and gives it a new timing:

* the path: a joint-space move (``joint``: straight pieces between the route's waypoints, where the simulated arm
  comes to rest) is followed piece by piece exactly; a straight tool move (``linear``: IK solutions along a line,
  a smooth curve in joint space) is a cubic spline through points of the simulated tick path every
  :data:`SPACING` rad of joint-space arc (it stays within micro-radians of that path);
* the timing: per piece, a time-optimal, jerk-limited rest-to-rest profile of the path parameter by Ruckig
  (Berscheid & Kroeger 2021), its limits the tightest the path's joint derivatives allow; the joints' velocity,
  acceleration and jerk are then evaluated along the whole profile every :data:`CHECK_DT` s (libfranka's 1 kHz)
  and the profile stretched in time until every joint is within every limit, and until the move lasts at least
  as long as it did in the simulation (the real arm is never faster than what was simulated).

Why Ruckig rather than TOPP-RA: TOPP-RA bounds velocity and acceleration only, and its bang-bang acceleration is
discontinuous (unbounded jerk); Franka's controller rejects commands whose jerk exceeds the limit.

``ruckig`` is imported only inside :func:`retime` (the ``robot`` extra).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import MissingExtraError, RobotError
from . import franka

#: a straight tool move's spline runs through its tick path every this many rad of joint-space arc
SPACING = 0.02
#: a joint-space move's path turns at a waypoint where its direction changes by more than this (rad)
CORNER = 1e-3
#: the limits are checked every CHECK_DT s along each profile (libfranka's control rate)
CHECK_DT = 0.001
#: the exported samples are EXPORT_DT s apart (and each piece's end is one)
EXPORT_DT = 0.05
#: the share of each limit the profile is planned for (the rest absorbs the spline's own curvature)
SAFETY = 0.95


@dataclass(frozen=True)
class Timed:
    """A timed joint trajectory: per sample its time (s from the start), positions, velocities, accelerations (rad,
    rad/s, rad/s^2); ``peak``: the largest share of each limit (velocity, acceleration, jerk) along the whole
    profile, checked every :data:`CHECK_DT` s."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    peak: tuple[float, float, float]

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def _dedupe(q: np.ndarray) -> np.ndarray:
    keep = [0] + [i for i in range(1, len(q)) if np.max(np.abs(q[i] - q[i - 1])) > 1e-9]
    return q[keep]


def _pieces(q: np.ndarray, curve: bool) -> list[np.ndarray]:
    """The path's pieces, each timed from rest to rest: one for a curve, else the straight runs between corners."""
    if curve or len(q) <= 2:
        return [q]
    d = np.diff(q, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    turn = np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0))
    cuts = [0] + [i + 1 for i in np.flatnonzero(turn > CORNER)] + [len(q) - 1]
    return [q[[a, b]] for a, b in zip(cuts, cuts[1:])]


class _Path:
    """``q(s)`` for ``s`` in [0, length] (joint-space arc length) with its first three derivatives."""

    def __init__(self, pts: np.ndarray):
        from scipy.interpolate import CubicSpline

        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self.length = float(arc[-1])
        if len(pts) == 2:
            self.line = (pts[0], (pts[1] - pts[0]) / self.length)
            return
        self.line = None
        n = max(2, int(math.ceil(self.length / SPACING)))
        s = np.linspace(0.0, self.length, n + 1)
        knots = np.stack([np.interp(s, arc, pts[:, j]) for j in range(pts.shape[1])], axis=1)
        self.spline = CubicSpline(s, knots, bc_type="natural")

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        if self.line is not None:
            a, u = self.line
            z = np.zeros((len(s), len(a)))
            return a + s[:, None] * u, np.broadcast_to(u, z.shape), z, z
        sp = self.spline
        return sp(s), sp(s, 1), sp(s, 2), sp(s, 3)


def _profile(length: float, vmax: float, amax: float, jmax: float):
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [length]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
    traj = Trajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):  # pragma: no cover - valid input
        raise RobotError(f"ruckig found no profile for a path of {length:g}")
    return traj


def _time_piece(pts: np.ndarray, min_duration: float) -> tuple[_Path, object, float, tuple[float, float, float]]:
    """A piece's path, its Ruckig profile, the stretch factor that brings every joint within every limit (and the
    piece to ``min_duration``), and the peak shares of the limits once stretched."""
    path = _Path(pts)
    probe = np.linspace(0.0, path.length, 200)
    _, d1, _, _ = path.at(probe)
    c1 = np.max(np.abs(d1), axis=0)
    # the path's own limits from the joints' along a straight path; its curvature (the centripetal terms) is
    # accounted for by the stretch below
    vs = SAFETY * float(np.min(franka.VELOCITY / np.maximum(c1, 1e-9)))
    as_ = SAFETY * float(np.min(franka.ACCELERATION / np.maximum(c1, 1e-9)))
    js = SAFETY * float(np.min(franka.JERK / np.maximum(c1, 1e-9)))
    traj = _profile(path.length, vs, as_, js)
    t = np.arange(0.0, traj.duration + CHECK_DT / 2, CHECK_DT)
    s, sd, sdd = (np.array(x) for x in zip(*(traj.at_time(float(x)) for x in t)))
    s, sd, sdd = s[:, 0], sd[:, 0], sdd[:, 0]
    sddd = np.gradient(sdd, t) if len(t) > 2 else np.zeros_like(sdd)
    _, q1, q2, q3 = path.at(np.clip(s, 0.0, path.length))
    v = q1 * sd[:, None]
    a = q2 * (sd ** 2)[:, None] + q1 * sdd[:, None]
    j = q3 * (sd ** 3)[:, None] + 3 * q2 * (sd * sdd)[:, None] + q1 * sddd[:, None]
    rv = float(np.max(np.abs(v) / franka.VELOCITY))
    ra = float(np.max(np.abs(a) / franka.ACCELERATION))
    rj = float(np.max(np.abs(j) / franka.JERK))
    k = max(1.0, rv, math.sqrt(ra), rj ** (1 / 3), min_duration / max(traj.duration, 1e-9))
    return path, traj, k, (rv / k, ra / k ** 2, rj / k ** 3)


def _samples(path: "_Path", traj, k: float, p: np.ndarray, t0: float) -> tuple[float, list]:
    """A piece's duration stretched by ``k`` and its exported samples ``(time, position, velocity, acceleration)``
    every EXPORT_DT s from ``t0`` and at its end (there at rest, at the piece's last point)."""
    dur = traj.duration * k
    n = max(1, int(math.ceil(dur / EXPORT_DT - 1e-9)))
    zero = np.zeros(p.shape[1])
    out = []
    for i in range(1, n + 1):
        u = min(dur, i * EXPORT_DT) if i < n else dur
        s, sd, sdd = (x[0] for x in traj.at_time(u / k))
        s = min(max(s, 0.0), path.length)
        qq, q1, q2, _ = path.at(np.array([s]))
        sd, sdd = sd / k, sdd / k ** 2
        out.append((t0 + u, p[-1] if i == n else qq[0], zero if i == n else q1[0] * sd,
                    zero if i == n else q2[0] * sd * sd + q1[0] * sdd))
    return dur, out


def retime(ticks: Sequence[Sequence[float]], *, curve: bool, min_duration: float = 0.0,
           start: Sequence[float] | None = None) -> Timed:
    """The move through ``ticks`` (real joint positions, one row per simulated control tick) from ``start`` (the
    arm's position before it, default the first tick), timed within the real Panda's limits (module docstring):
    ``curve`` for a straight tool move (a spline), else a joint-space move (straight pieces).  Samples every
    :data:`EXPORT_DT` s and at each piece's end; at rest at both ends; lasting at least ``min_duration`` s."""
    try:
        import ruckig  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the install
        raise MissingExtraError("--trajectories (time parameterisation)", "robot", "ruckig") from e
    q = np.asarray(ticks, dtype=float)
    if start is not None:
        q = np.vstack([np.asarray(start, dtype=float), q])
    q = _dedupe(q)
    zero = np.zeros((1, q.shape[1]))
    if len(q) == 1:
        return Timed(np.zeros(1), q.copy(), zero, zero, (0.0, 0.0, 0.0))
    pieces = _pieces(q, curve)
    total = sum(float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) for p in pieces)
    times, pos, vel, acc = [0.0], [q[0]], [zero[0]], [zero[0]]
    peak = [0.0, 0.0, 0.0]
    t0 = 0.0
    for p in pieces:
        share = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) / total
        path, traj, k, pk = _time_piece(p, min_duration * share)
        peak = [max(x, y) for x, y in zip(peak, pk)]
        while True:
            dur, samples = _samples(path, traj, k, p, t0)
            # the limits were checked every CHECK_DT s of the profile; an exported sample between two of those may
            # lie a little beyond one (1.01x the acceleration limit, 1 of 108,662 points in bench_robot): stretch
            # until every exported point is within every limit too
            over = max(float(np.max(np.abs([v for _, _, v, _ in samples]) / franka.VELOCITY)),
                       math.sqrt(float(np.max(np.abs([a for _, _, _, a in samples]) / franka.ACCELERATION))))
            if over <= 1.0:
                break
            k *= over * (1 + 1e-6)
        for t, qq, v, a in samples:
            times.append(t)
            pos.append(qq)
            vel.append(v)
            acc.append(a)
        t0 += dur
    return Timed(np.array(times), np.array(pos), np.array(vel), np.array(acc), tuple(peak))
