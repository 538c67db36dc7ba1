"""An automatic Push-T expert: pushing primitives chosen by simulation on a physics replica.

Each decision enumerates pushes (a contact point on the T's outline, a push direction, a speed),
simulates every push on an exact replica of the physics, and keeps the one whose outcome lies closest
to the goal (keypoint error), with a small charge for travel. The agent then travels to the contact
along a path that keeps clear of the block (and, for obstacle-aware experts, of the obstacle regions),
pushes, and decides again. Straight approaches and steady pushes give smooth, consistent targets,
which is what a policy imitates well; random contact jitter and tie-breaking give varied paths.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely.geometry as sg
import torch

from inspo_bench.core.constraints import KeepOut, total_violation
from inspo_bench.tasks.pusht import geometry
from inspo_bench.tasks.pusht.sim import PushTSim

TRAVEL_SPEED = 15.0  # px per action while travelling
CONTACT_GAP = 4.0  # px between the agent's disc and the block before a push
BLOCK_CLEARANCE = 8.0  # px the travelling disc keeps from the block
OBSTACLE_MARGIN = 10.0  # px the expert keeps from obstacle regions (the PD tracking lags and cuts corners)
TRAVEL_COST = 0.01  # keypoint px charged per px of travel
FINE_ERROR = 10.0  # below this keypoint error, a push that reaches success outranks all others


@dataclass(frozen=True)
class Push:
    start: np.ndarray  # agent centre before contact
    direction: np.ndarray  # unit vector
    targets: np.ndarray  # (k, 2) targets of the push itself
    travel: np.ndarray  # (m, 2) targets that bring the agent to `start`
    outcome: float  # keypoint error after the simulated push


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polyline every `spacing` px (the last point included), excluding the first."""
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    total = lengths.sum()
    if total < 1e-9:
        return points[-1:].copy()
    n = max(1, int(np.ceil(total / spacing)))
    s = np.linspace(0.0, total, n + 1)[1:]
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    out = np.empty((n, 2))
    for d in range(2):
        out[:, d] = np.interp(s, cum, points[:, d])
    return out


class PushTExpert:
    """Closed-loop expert: `act(sim)` returns the next absolute target for the agent."""

    def __init__(self, seed: int, keep_out: Sequence[KeepOut] = ()) -> None:
        self.rng = np.random.default_rng(seed)
        self.keep_out = list(keep_out)
        self.blocked = self._occupancy(self.keep_out) if self.keep_out else None
        self.replica = PushTSim(traced=False)
        self.queue: deque[np.ndarray] = deque()

    # -- public ------------------------------------------------------------------------------
    def act(self, sim: PushTSim) -> np.ndarray:
        if not self.queue:
            self._plan(sim)
        return self.queue.popleft()

    # -- planning ----------------------------------------------------------------------------
    def _plan(self, sim: PushTSim) -> None:
        pose, agent = sim.block_pose, sim.agent_pos
        error = geometry.keypoint_error(pose)
        best = None
        for push in self._candidates(sim, error):
            score = push.outcome + TRAVEL_COST * self._path_length(agent, push.travel)
            score += self.rng.gumbel() * 0.02 * min(error, 20.0)
            if best is None or score < best[0]:
                best = (score, push)
        if best is None or best[1].outcome >= error - 0.05:
            # No push improves: wiggle a little in place to change the contact configuration.
            jitter = agent + self.rng.normal(0.0, 6.0, 2)
            self.queue.append(np.clip(jitter, 0.0, 512.0))
            return
        push = best[1]
        self.queue.extend(push.travel)
        if len(push.travel) > 1:
            self.queue.append(push.start)  # settle before touching the block
        self.queue.extend(push.targets)
        self.queue.append(push.targets[-1])

    def _candidates(self, sim: PushTSim, error: float):
        pose, agent = sim.block_pose, sim.agent_pos
        outline = geometry.to_world(geometry.OUTLINE_LOCAL, pose)
        shape = geometry.block_shape(pose)
        speed = float(np.clip(error / 3.0, 1.5, 10.0))
        max_steps = int(np.clip(np.ceil(2.5 * error / speed), 2, 12))
        offset = self.rng.uniform(0.0, 1.0)
        for i in range(len(outline)):
            a, b = outline[i], outline[(i + 1) % len(outline)]
            edge = b - a
            length = float(np.linalg.norm(edge))
            normal = np.array([edge[1], -edge[0]]) / length  # outward for a counter-clockwise outline
            for s in (np.arange(offset, length / 12.0) * 12.0)[:8]:
                if s < 6.0 or s > length - 6.0:
                    continue
                contact = a + edge * (s / length)
                for tilt in self.rng.choice([-0.35, 0.0, 0.35], size=2, replace=False):
                    c, si = np.cos(tilt), np.sin(tilt)
                    direction = -np.array([c * normal[0] - si * normal[1], si * normal[0] + c * normal[1]])
                    push = self._simulate(sim, shape, agent, contact, direction, speed, max_steps)
                    if push is not None:
                        yield push

    def _simulate(self, sim, shape, agent, contact, direction, speed, max_steps) -> Push | None:
        start = contact - direction * (geometry.AGENT_RADIUS + CONTACT_GAP)
        if shape.distance(sg.Point(start)) < geometry.AGENT_RADIUS + 1.0:
            return None
        travel = self._route(agent, start, direction, shape, sim.block_pose)
        if travel is None:
            return None
        replica = self.replica
        replica.set_state(start, np.zeros(2), sim.block_pose)
        best_k, best_error, targets = 0, np.inf, []
        for k in range(1, max_steps + 1):
            target = start + direction * (speed * k + CONTACT_GAP)
            targets.append(target)
            replica.drive(target)
            err = geometry.keypoint_error(replica.block_pose)
            if err < FINE_ERROR and geometry.coverage(replica.block_pose) > geometry.SUCCESS_COVERAGE + 0.005:
                err = -1.0  # this push finishes the task
            if err < best_error:
                best_k, best_error = k, err
        push_targets = np.clip(np.array(targets[:best_k]), 0.0, 512.0)
        if self.keep_out and self._hits_obstacle(np.vstack([start, push_targets])):
            return None
        return Push(start, direction, push_targets, travel, best_error)

    # -- paths -------------------------------------------------------------------------------
    def _route(self, agent, start, direction, shape, pose) -> np.ndarray | None:
        """Targets from the agent to `start` that keep clear of the block (and obstacles)."""
        clear = geometry.AGENT_RADIUS + BLOCK_CLEARANCE
        if np.linalg.norm(start - agent) < 2.0:
            return np.array([start])
        if sg.LineString([agent, start]).distance(shape) >= clear - BLOCK_CLEARANCE / 2:
            options = [np.array([agent, start])]
        else:
            centre = np.asarray(shape.centroid.coords[0])
            radius = max(np.linalg.norm(np.asarray(shape.convex_hull.exterior.coords) - centre, axis=1)) + clear
            entry = start - direction * max(radius - np.linalg.norm(start - centre), 0.0) * 1.2
            options = [self._orbit(agent, entry, centre, radius, sense, start) for sense in (1.0, -1.0)]
            options.sort(key=self._path_length_of)
        for path in options:
            if self.keep_out and self._hits_obstacle(path):
                continue
            return np.clip(_resample(path, TRAVEL_SPEED), 0.0, 512.0)
        return None

    @staticmethod
    def _orbit(agent, entry, centre, radius, sense, start) -> np.ndarray:
        a0 = np.arctan2(*(agent - centre)[::-1])
        a1 = np.arctan2(*(entry - centre)[::-1])
        sweep = (a1 - a0) % (2 * np.pi) if sense > 0 else -((a0 - a1) % (2 * np.pi))
        r0 = max(radius, np.linalg.norm(agent - centre))
        angles = a0 + np.linspace(0.0, 1.0, 12) * sweep
        radii = np.linspace(r0, radius, 12)
        arc = centre + np.stack([np.cos(angles), np.sin(angles)], 1) * radii[:, None]
        return np.vstack([agent, arc, entry, start])

    @staticmethod
    def _path_length_of(path: np.ndarray) -> float:
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())

    @staticmethod
    def _path_length(agent: np.ndarray, travel: np.ndarray) -> float:
        return float(np.linalg.norm(np.diff(np.vstack([agent, travel]), axis=0), axis=1).sum())

    @staticmethod
    def _occupancy(keep_out: list[KeepOut]) -> np.ndarray:
        """A 1-px grid over the arena: True where the disc centre would come within the margin."""
        axis = torch.arange(512, dtype=torch.float64) + 0.5
        grid = torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1)
        return (total_violation(keep_out, grid, margin=OBSTACLE_MARGIN) > 0).numpy()

    def _hits_obstacle(self, path: np.ndarray) -> bool:
        points = _resample(np.vstack([path[:1], path]), 2.0)
        cells = np.clip(points.astype(int), 0, 511)
        return bool(self.blocked[cells[:, 0], cells[:, 1]].any())


def run_expert(sim: PushTSim, expert: PushTExpert, max_steps: int,
               patience: int | None = None) -> dict[str, np.ndarray | float | int]:
    """Roll the expert out in `sim` until success or `max_steps`; returns the episode's arrays.

    With `patience`, give up once the keypoint error has not improved by 0.5 px for that many steps
    (a scene generator only needs to know that the expert is stuck).
    """
    feats, acts, states, paths = [], [], [], []
    best_cov, best_error, last_gain = 0.0, np.inf, 0
    for step in range(max_steps):
        error = geometry.keypoint_error(sim.block_pose)
        if error < best_error - 0.5:
            best_error, last_gain = error, step
        if patience is not None and step - last_gain > patience:
            break
        feats.append(sim.features())
        states.append(sim.state_vector())
        target = expert.act(sim)
        acts.append(target)
        paths.append(sim.step(target))
        best_cov = max(best_cov, sim.coverage())
        if best_cov > geometry.SUCCESS_COVERAGE:
            break
    return {"obs": np.array(feats), "action": np.array(acts), "state": np.array(states),
            "agent_path": np.concatenate(paths), "coverage": best_cov, "steps": len(acts)}
