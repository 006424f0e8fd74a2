"""Collision-aware joint-space motion: routes around obstacles, shortcut, time-parameterised.

The simulated Panda (:mod:`deskorg.robot.arm`) moves its tool in straight lines where it can (down to a grasp, up
from it, across at the carry height).  Where a straight move cannot be followed (IK misses, the arm or the load it
carries would hit an object, the desk or the other arm) the move is routed in joint space instead:

* :func:`plan_route` — RRT-Connect (Kuffner & LaValle 2000) between two configurations of one arm, every edge
  collision-checked at :data:`RESOLUTION`, then shortcut (random pairs of waypoints joined where the straight
  joint-space edge between them is free);
* :func:`time_parameterise` — the piecewise-linear route timed joint-synchronously, a trapezoidal speed profile
  per segment (rest at every waypoint, so the arm follows exactly the checked segments) within each joint's
  speed and acceleration limit, sampled every control tick.

The collision test is a callable ``hit(q) -> str | None`` (what ``q`` would hit, ``None`` when free), so this
module knows nothing of MuJoCo: :class:`deskorg.robot.collision.PathChecker` supplies it from the same model the
simulator runs.  A route is refused only when no route was found, and the refusal says why (the start or the
goal itself in collision, or the search exhausted).

The search is OMPL's RRTConnect where ``ompl`` is installed (:data:`PLANNER`: faster at equal settings, measured
in ``docs/plan.md``), held to the same edge check, with our RRT-Connect behind it; ``mplib`` 0.2.1 needs
``numpy < 2`` and plans on a second (FCL) model of the arm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import NoRoute  # noqa: F401  (re-exported: raised here)

#: the largest joint change (rad, any joint) between two collision checks along an edge
RESOLUTION = 0.015
#: the search checks edges this coarsely (rad) and the route found is then checked again edge by edge at
#: RESOLUTION (searched again at RESOLUTION if that finds a hit): on the route-around benchmark's carries the
#: search took 0.21 s instead of 0.53 s, and no route found coarsely failed the fine check
COARSE = 0.05
#: RRT-Connect's extension step (rad, max-norm)
STEP = 0.3
#: tree growths before the search gives up, and its limit (CPU s; OMPL, when installed, gets wall s of it)
MAX_ITERS = 3000
TIME_LIMIT = 5.0
#: the share of samples drawn near the straight joint path (normal, LOCAL_SIGMA rad per joint), the rest uniform
#: over the joint limits (one in ten is the other tree's node: a goal bias)
LOCAL = 0.5
LOCAL_SIGMA = 0.5
#: shortcut attempts on a found route
SHORTCUTS = 80
#: joint acceleration limit (rad/s^2) for the time parameterisation (the Panda allows 7.5-20; the simulated
#: servos follow ~0.9 rad/s at most, see arm.JOINT_SPEED)
ACCEL = 1.0

Hit = Callable[[np.ndarray], "str | None"]


def edge_hit(hit: Hit, a: np.ndarray, b: np.ndarray, resolution: float = RESOLUTION,
             include_start: bool = False) -> str | None:
    """What the straight joint-space edge from ``a`` to ``b`` would hit (checked every ``resolution`` rad of the
    joint that moves most, and at ``b``), or ``None``."""
    n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution)))
    for k in range(0 if include_start else 1, n + 1):
        why = hit(a + (b - a) * (k / n))
        if why is not None:
            return why
    return None


class _Tree:
    def __init__(self, root: np.ndarray, cap: int):
        self.q = np.empty((cap, root.size))
        self.q[0] = root
        self.parent = np.full(cap, -1, dtype=int)
        self.n = 1

    def nearest(self, q: np.ndarray) -> int:
        return int(np.argmin(np.max(np.abs(self.q[:self.n] - q), axis=1)))

    def add(self, q: np.ndarray, parent: int) -> int:
        self.q[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def branch(self, i: int) -> list[np.ndarray]:
        out = []
        while i >= 0:
            out.append(self.q[i].copy())
            i = int(self.parent[i])
        return out


def _extend(tree: _Tree, target: np.ndarray, hit: Hit, step: float, resolution: float) -> tuple[int, bool]:
    """One RRT extension of ``tree`` towards ``target``: (new node or -1, reached the target)."""
    i = tree.nearest(target)
    a = tree.q[i]
    d = float(np.max(np.abs(target - a)))
    b = target if d <= step else a + (target - a) * (step / d)
    if edge_hit(hit, a, b, resolution) is not None:
        return -1, False
    return tree.add(b.copy(), i), d <= step


def _connect(tree: _Tree, target: np.ndarray, hit: Hit, step: float, resolution: float) -> tuple[int, bool]:
    """Extend ``tree`` towards ``target`` until it reaches it or is blocked: (last node or -1, reached)."""
    last = -1
    while True:
        j, reached = _extend(tree, target, hit, step, resolution)
        if j < 0:
            return last, False
        last = j
        if reached:
            return last, True


def plan_route(q0: Sequence[float], q1: Sequence[float], hit: Hit, *, low: Sequence[float],
               high: Sequence[float], seed: int = 0, max_iters: int = MAX_ITERS, time_limit: float = TIME_LIMIT,
               resolution: float = RESOLUTION, step: float = STEP, shortcuts: int = SHORTCUTS,
               coarse: float = COARSE, planner: str | None = None) -> list[np.ndarray]:
    """A collision-free piecewise-linear joint-space route from ``q0`` to ``q1`` (its waypoints, both ends
    included; every edge free at ``resolution``) within the joint limits ``low``..``high``: the direct edge when
    it is free, else RRT-Connect checking edges at ``coarse``, then shortcut, then every edge checked at
    ``resolution`` (and searched again at ``resolution`` when one fails).  ``planner``: ``"ompl"`` (OMPL's
    RRTConnect and path simplifier, the default when ``ompl`` is installed: faster at equal settings, see
    :data:`PLANNER`) or ``"ours"``; OMPL's route is held to the same edge check, and ours searches when OMPL finds
    none that passes.  Deterministic for a ``seed``.  Raises :class:`NoRoute` saying why when there is none: an end
    in collision (no route can help), or the search exhausted ``max_iters`` growths or ``time_limit`` CPU seconds of the
    calling thread (other threads' work, such as rendering a video, does not count; OMPL's share of it: wall
    seconds, its own clock)."""
    a, b = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    lo, hi = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    for name, q in (("start", a), ("goal", b)):
        why = hit(q)
        if why is not None:
            raise NoRoute(f"the {name} configuration itself is in collision: {why}")
        if np.any(q < lo - 1e-6) or np.any(q > hi + 1e-6):
            raise NoRoute(f"the {name} configuration is outside the joint limits")
    if edge_hit(hit, a, b, resolution) is None:
        return [a, b]
    t0 = time.perf_counter()
    # our search's budget is this thread's CPU seconds: a wall-clock one made a route found at low load fail at load
    # 13 (1298 growths in 5 s) and the outcome depend on what else the machine ran, not on the seed; the whole
    # process's CPU (process_time) also counted --video's render thread drawing frames meanwhile
    c0 = time.thread_time()

    def free(way) -> bool:
        return way is not None and all(edge_hit(hit, p, q, resolution) is None for p, q in zip(way, way[1:]))

    if (planner or PLANNER) == "ompl":
        for res in ([coarse] if coarse > resolution else []) + [resolution]:
            way = _ompl_search(a, b, hit, lo, hi, seed, min(time_limit, OMPL_TIME) - (time.perf_counter() - t0), res)
            if free(way):
                return way
    if coarse > resolution:
        way = _search(a, b, hit, lo, hi, seed, max_iters, (c0, time_limit), coarse, step, shortcuts)
        if free(way):
            return way
    return _search(a, b, hit, lo, hi, seed, max_iters, (c0, time_limit), resolution, step, shortcuts)


def _ompl_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("ompl") is not None


#: the route search plan_route uses by default: OMPL's RRTConnect + simplifySolution when ``ompl`` is installed (on
#: bench_robot's route problems at equal settings, the same collision check, edges searched at COARSE and the route
#: checked at RESOLUTION: 0.056 s CPU median against ours 0.221 s, 9/9 solved both; at RESOLUTION throughout 0.138 s
#: against 0.614 s, 9/9 against 6/9), else our RRT-Connect
PLANNER = "ompl" if _ompl_available() else "ours"
#: OMPL's share of a route search's time (s): when it finds nothing that passes in this, ours searches (bounded by
#: MAX_ITERS), so a refusal costs at most this much more than before
OMPL_TIME = 1.0


def _ompl_search(a, b, hit: Hit, lo, hi, seed: int, time_limit: float, resolution: float):
    """OMPL's RRTConnect from ``a`` to ``b`` within ``lo``..``hi``, motions checked every ``resolution`` rad (as a
    share of the space's extent, OMPL's setting), simplified; seeded: its waypoints, or ``None`` when unsolved."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if time_limit <= 0:
        return None
    # OMPL logs to stderr; a reseed after the first sampler existed is logged as an error, though new planners
    # sample from the new seed (tests/robot/test_motion.py checks a route is the same whatever ran before it)
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)  # OMPL's seed must be > 0
    n = len(a)
    sp = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    sp.setBounds(bounds)
    sp.setLongestValidSegmentFraction(resolution / sp.getMaximumExtent())
    ss = og.SimpleSetup(sp)
    ss.setStateValidityChecker(lambda s: hit(np.array([s[i] for i in range(n)])) is None)
    start, goal = sp.allocState(), sp.allocState()
    for i in range(n):
        start[i], goal[i] = float(a[i]), float(b[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    if not ss.solve(float(time_limit)) or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution()
    path = ss.getSolutionPath()
    way = [np.array([path.getState(k)[i] for i in range(n)]) for k in range(path.getStateCount())]
    way[0], way[-1] = a.copy(), b.copy()
    return way


def _search(a, b, hit: Hit, lo, hi, seed: int, max_iters: int, clock: tuple[float, float], resolution: float,
            step: float, shortcuts: int) -> list[np.ndarray]:
    """RRT-Connect from ``a`` to ``b`` with edges checked at ``resolution``, then shortcut (see plan_route);
    ``clock``: (the calling thread's CPU time when the whole search began, its limit in CPU seconds)."""
    rng = np.random.default_rng(seed)
    t0, time_limit = clock
    ta, tb = _Tree(a, max_iters + 2), _Tree(b, max_iters + 2)
    swapped = False
    for it in range(max_iters):
        if time.thread_time() - t0 > time_limit:
            raise NoRoute(f"no collision-free route found in {time_limit:g} s CPU ({it} tree growths)")
        # a goal bias keeps the common case (one detour around one obstacle) short
        u = rng.random()
        if u < 0.1:
            sample = tb.q[rng.integers(tb.n)]
        elif u < 0.1 + LOCAL:
            # near the straight joint path: a detour around one obstacle usually stays close to both postures
            sample = np.clip(a + (b - a) * rng.random() + rng.normal(0.0, LOCAL_SIGMA, a.size), lo, hi)
        else:
            sample = rng.uniform(lo, hi)
        j, _ = _extend(ta, sample, hit, step, resolution)
        if j >= 0:
            k, reached = _connect(tb, ta.q[j], hit, step, resolution)
            if reached:
                path_a, path_b = ta.branch(j)[::-1], tb.branch(k)
                path = path_a + path_b[1:]
                if swapped:
                    path = path[::-1]
                return shortcut(path, hit, rng, shortcuts, resolution)
        ta, tb = tb, ta
        swapped = not swapped
    raise NoRoute(f"no collision-free route found in {max_iters} tree growths")


def shortcut(path: list[np.ndarray], hit: Hit, rng, tries: int = SHORTCUTS,
             resolution: float = RESOLUTION) -> list[np.ndarray]:
    """``path`` with random pairs of waypoints joined directly wherever that edge is collision-free (the ends
    kept); then every waypoint that its neighbours can skip dropped."""
    path = list(path)
    for _ in range(tries):
        if len(path) <= 2:
            break
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        if edge_hit(hit, path[i], path[j], resolution) is None:
            path = path[:i + 1] + path[j:]
    i = 0
    while i + 2 < len(path):
        if edge_hit(hit, path[i], path[i + 2], resolution) is None:
            del path[i + 1]
        else:
            i += 1
    return path


@dataclass(frozen=True)
class Trajectory:
    """A timed joint trajectory: ``times`` (s from its start), ``positions`` and ``velocities`` (rad, rad/s),
    one row per sample."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def time_parameterise(waypoints: Sequence[np.ndarray], *, vmax: float | Sequence[float],
                      amax: float | Sequence[float] = ACCEL, dt: float = 0.01) -> Trajectory:
    """Time ``waypoints`` (a piecewise-linear route) joint-synchronously: per segment a trapezoidal (or, when short,
    triangular) speed profile from rest to rest, the joint that moves most at its limit, sampled every ``dt`` s and
    at every waypoint.  Every sample lies on the route's segments, so a route checked segment by segment is
    checked as timed."""
    qs = [np.asarray(q, dtype=float) for q in waypoints]
    vm = np.broadcast_to(np.asarray(vmax, dtype=float), qs[0].shape)
    am = np.broadcast_to(np.asarray(amax, dtype=float), qs[0].shape)
    times, pos, vel = [0.0], [qs[0]], [np.zeros_like(qs[0])]
    t = 0.0
    for a, b in zip(qs, qs[1:]):
        d = b - a
        moving = np.abs(d) > 1e-12
        if not moving.any():
            continue
        # the path parameter s in [0, 1]: its speed and acceleration limits from the joints that move
        sv = float(np.min(vm[moving] / np.abs(d[moving])))
        sa = float(np.min(am[moving] / np.abs(d[moving])))
        ta = sv / sa
        if sa * ta * ta >= 1.0:  # never reaches full speed: a triangle
            ta = math.sqrt(1.0 / sa)
            sv = sa * ta
            tc = 0.0
        else:
            tc = (1.0 - sa * ta * ta) / sv
        total = 2 * ta + tc
        n = max(1, int(math.ceil(total / dt)))
        for k in range(1, n + 1):
            u = total * k / n
            if u < ta:
                s, v = 0.5 * sa * u * u, sa * u
            elif u < ta + tc:
                s, v = 0.5 * sa * ta * ta + sv * (u - ta), sv
            else:
                r = total - u
                s, v = 1.0 - 0.5 * sa * r * r, sa * r
            times.append(t + u)
            pos.append(a + d * min(1.0, s))
            vel.append(d * v)
        t += total
    return Trajectory(np.array(times), np.array(pos), np.array(vel))


def substeps(q: np.ndarray, last: np.ndarray, *, dt: float, vmax: float) -> int:
    """Into how many control ticks of ``dt`` the simulated controller splits the move of its joint targets from
    ``last`` to ``q``, so that no joint target moves faster than ``vmax`` (the one count the controller plays,
    :meth:`deskorg.robot.controller.ArmController.play`, and the export times, :func:`tick_times`)."""
    return max(1, int(math.ceil(float(np.max(np.abs(np.asarray(q, dtype=float) - last))) / (vmax * dt) - 1e-9)))


def tick_times(ticks: Sequence[np.ndarray], *, dt: float, vmax: float, start: np.ndarray | None = None) -> np.ndarray:
    """When each joint target of ``ticks`` (one per control tick) is reached as the simulated controller plays
    them (:meth:`deskorg.robot.controller.ArmController.go`): one tick of ``dt`` each, split into as many ticks as keep
    every joint under ``vmax``; from ``start`` (default: the first target, reached at once)."""
    last = np.asarray(ticks[0] if start is None else start, dtype=float)
    t, out = 0.0, []
    for q in ticks:
        q = np.asarray(q, dtype=float)
        t += dt * substeps(q, last, dt=dt, vmax=vmax)
        out.append(t)
        last = q
    return np.array(out)


def resample(ticks: Sequence[np.ndarray], times: np.ndarray, every: int) -> Trajectory:
    """Every ``every``-th of ``ticks`` (and the last) with its time and its velocity (central differences over the
    ticks; zero at the ends, where the moves come to rest)."""
    q = np.asarray(ticks, dtype=float)
    t = np.asarray(times, dtype=float)
    v = np.zeros_like(q)
    if len(q) > 2:
        v[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    keep = sorted(set(range(every - 1, len(q), every)) | {len(q) - 1})
    return Trajectory(t[keep], q[keep], v[keep])
