"""Speed of huma's numba ORCA (``orca_step``) against navground's ORCA, in µs per crowd step.

Scenario: an antipodal circle swap (r = 0.3 m, 1 m/s, dt = 0.1 s) with 6 or 20 agents, with
no segments or with 200 wall segments scattered around the circle (within reach of the agents
at the start and the end). The trajectory is produced by ``orca_step``; every solver is then
timed on the same recorded states, so all columns solve identical problems:

* ``huma orca_step``: the public call, input checks included;
* ``huma kernel``: the numba kernel alone (what a caller with validated arrays pays);
* ``navground python``: navground's ORCA behaviours driven from Python, created once, with
  state, target and neighbour lists updated each step (how CrowdNav-style glue uses it);
* ``navground sim``: navground's own C++ ``World.update`` (its neighbour search, ORCA and
  integration) on the same start, for a native-loop reference.

Run:  python3 benchmarks/bench_orca.py [--repeats 5]   (single-threaded numbers: set
NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 to match docs/orca.md).
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import time

import numpy as np

from huma.sim.crowd.orca_solver import _orca_kernel, orca_step

RADIUS, SPEED, DT, TAU, TAU_OBST, NEIGHBOR_DIST = 0.3, 1.0, 0.1, 2.0, 1.0, 5.0


def scenario(n_agents: int, n_segments: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    circle = 3.0 if n_agents <= 6 else 5.0
    angles = 2 * np.pi * np.arange(n_agents) / n_agents
    start = circle * np.stack([np.cos(angles), np.sin(angles)], 1)
    goals = -start.copy()
    start += rng.uniform(-0.05, 0.05, start.shape)
    centre_r = rng.uniform(circle + 0.6, circle + 4.0, n_segments)
    centre_a = rng.uniform(0, 2 * np.pi, n_segments)
    centres = centre_r[:, None] * np.stack([np.cos(centre_a), np.sin(centre_a)], 1)
    half = rng.uniform(0.25, 1.0, n_segments)[:, None]
    heading = rng.uniform(0, np.pi, n_segments)
    direction = np.stack([np.cos(heading), np.sin(heading)], 1)
    segments = np.concatenate([centres - half * direction, centres + half * direction], 1)
    return start, goals, segments.reshape(-1, 4)


def run_swap(start, goals, segments, steps: int, dt: float = DT, seed: int = 0, solver=None):
    """Walk the swap for ``steps`` steps (or until all arrive) with huma's ORCA or ``solver``.

    Returns the recorded (positions, velocities, pref) states, the minimum centre distance and
    the time at which every agent was within 0.05 m of its goal (inf if not).
    """
    rng = np.random.default_rng(seed)
    k = len(start)
    positions, velocities = start.copy(), np.zeros((k, 2))
    radii, max_speeds = np.full(k, RADIUS), np.full(k, SPEED)
    states, min_gap, arrival = [], np.inf, np.inf
    for step in range(steps):
        to_goal = goals - positions
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
        pref = to_goal / np.maximum(dist, 1e-12) * np.minimum(SPEED, dist / dt)
        pref += 1e-3 * rng.standard_normal((k, 2))
        states.append((positions.copy(), velocities.copy(), pref))
        if solver is None:
            velocities = orca_step(positions, velocities, radii, pref, max_speeds, segments,
                                   time_horizon=TAU, time_horizon_obst=TAU_OBST,
                                   neighbor_dist=NEIGHBOR_DIST, dt=dt)
        else:
            velocities = solver.step(positions, velocities, pref)
        positions = positions + dt * velocities
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + 1e9 * np.eye(k)
        min_gap = min(min_gap, gaps.min())
        if (np.linalg.norm(goals - positions, axis=1) < 0.05).all():
            arrival = (step + 1) * dt
            break
    return states, min_gap, arrival


def median_us(calls, repeats: int) -> float:
    """Median µs of one call, over ``repeats`` passes through ``calls``.

    The median of single calls is robust to other jobs preempting this one on a shared machine.
    """
    times = []
    for _ in range(repeats):
        for call in calls:
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e6


def time_huma(states, segments, repeats: int) -> tuple[float, float]:
    k = len(states[0][0])
    radii, max_speeds = np.full(k, RADIUS), np.full(k, SPEED)
    share, reactive, out = np.full(k, 0.5), np.ones(k, np.bool_), np.empty((k, 2))
    public = [functools.partial(orca_step, p, v, radii, pref, max_speeds, segments,
                                time_horizon=TAU, time_horizon_obst=TAU_OBST,
                                neighbor_dist=NEIGHBOR_DIST, dt=DT) for p, v, pref in states]
    kernel = [functools.partial(_orca_kernel, p, v, radii, pref, max_speeds, segments, TAU,
                                TAU_OBST, NEIGHBOR_DIST, DT, share, reactive, out)
              for p, v, pref in states]
    return median_us(public, repeats), median_us(kernel, repeats)


class NavgroundOrca:
    """navground's ORCA behaviours driven from Python: created once, state updated per step."""

    def __init__(self, n_agents: int, segments: np.ndarray, dt: float = DT):
        from navground import core

        self.core, self.dt = core, dt
        lines = [core.LineSegment(s[:2], s[2:]) for s in segments]
        self.behaviors = []
        for _ in range(n_agents):
            behavior = core.Behavior.make_type("ORCA")
            behavior.kinematics = core.kinematics.OmnidirectionalKinematics(SPEED, 10.0)
            behavior.radius = RADIUS
            behavior.optimal_speed = SPEED
            behavior.time_horizon = TAU
            behavior.static_time_horizon = TAU_OBST
            behavior.horizon = NEIGHBOR_DIST
            behavior.environment_state.line_obstacles = lines
            self.behaviors.append(behavior)

    def step(self, positions, velocities, pref) -> np.ndarray:
        core, k = self.core, len(positions)
        out = np.empty((k, 2))
        for a, behavior in enumerate(self.behaviors):
            behavior.position = positions[a]
            behavior.velocity = velocities[a]
            behavior.target = core.Target.Velocity(pref[a])
            behavior.environment_state.neighbors = [
                core.Neighbor(positions[b], RADIUS, velocities[b], b) for b in range(k)
                if b != a and np.hypot(*(positions[b] - positions[a])) <= NEIGHBOR_DIST]
            out[a] = behavior.compute_cmd(self.dt).velocity
        return out


def time_navground_python(states, segments, repeats: int) -> float:
    solver = NavgroundOrca(len(states[0][0]), segments)
    return median_us([functools.partial(solver.step, *state) for state in states], repeats)


def time_navground_sim(start, goals, segments, steps: int, repeats: int) -> float:
    from navground import core, sim

    worlds = []  # one fresh world per pass, each stepped through the swap
    for _ in range(repeats):
        world = sim.World()
        for s in segments:
            world.add_wall(sim.Wall(s[:2], s[2:]))
        for a in range(len(start)):
            behavior = core.Behavior.make_type("ORCA")
            behavior.time_horizon = TAU
            behavior.static_time_horizon = TAU_OBST
            behavior.horizon = NEIGHBOR_DIST
            agent = sim.Agent(
                radius=RADIUS, behavior=behavior,
                kinematics=core.kinematics.OmnidirectionalKinematics(SPEED, 10.0),
                task=sim.tasks.WaypointsTask(waypoints=[goals[a]], loop=False, tolerance=0.05),
                state_estimations=[sim.state_estimations.BoundedStateEstimation(
                    range=NEIGHBOR_DIST)])
            agent.position = start[a]
            world.add_agent(agent)
        world.update(DT)  # prepare (first step builds its internal structures)
        worlds.append(world)
    return median_us([functools.partial(world.update, DT) for world in worlds
                      for _ in range(steps)], 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=150, help="recorded steps per scenario")
    parser.add_argument("--repeats", type=int, default=5, help="passes over the states")
    args = parser.parse_args()
    have_navground = importlib.util.find_spec("navground.core") is not None
    if not have_navground:
        print("navground not installed (pip install navground): its columns are skipped")
    warm = scenario(3, 2)
    run_swap(*warm, steps=2)  # JIT / cache load outside the timings
    header = (f"{'agents':>6} {'segments':>8} {'huma orca_step':>15} {'steps/s':>9}"
              f" {'huma kernel':>12} {'navground python':>17} {'navground sim':>14}"
              f" {'python/huma':>12}")
    print(f"µs per crowd step (median over {args.repeats} passes of {args.steps} states)")
    print(header)
    for n_agents in (6, 20):
        for n_segments in (0, 200):
            start, goals, segments = scenario(n_agents, n_segments)
            states, _, _ = run_swap(start, goals, segments, args.steps)
            call, kernel = time_huma(states, segments, args.repeats)
            row = f"{n_agents:>6} {n_segments:>8} {call:>15.1f} {1e6 / call:>9,.0f} {kernel:>12.1f}"
            if have_navground:
                py = time_navground_python(states, segments, args.repeats)
                native = time_navground_sim(start, goals, segments, args.steps, args.repeats)
                row += f" {py:>17.1f} {native:>14.1f} {py / call:>11.1f}x"
            print(row)
    print()
    print("circle swap quality, no segments: min centre distance (2r = 0.6) / all-arrived time,"
          " seeds 0-2")
    for n_agents in (6, 20):
        for dt in (0.1, 0.25):
            cells = []
            for name in ("huma", "navground") if have_navground else ("huma",):
                runs = []
                for seed in range(3):
                    start, goals, segments = scenario(n_agents, 0, seed=seed)
                    solver = None if name == "huma" else NavgroundOrca(n_agents, segments, dt)
                    _, gap, arrival = run_swap(start, goals, segments, int(60 / dt), dt, seed,
                                               solver)
                    runs.append(f"{gap:.3f}/{arrival:.1f}s")
                cells.append(f"{name}: " + " ".join(runs))
            print(f"{n_agents:>3} agents dt {dt:<4}  " + "   ".join(cells))


if __name__ == "__main__":
    main()
