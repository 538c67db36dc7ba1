"""The T block's geometry, its keypoints and coverage, shared by the simulator wrapper and the expert."""

from __future__ import annotations

import numpy as np
import shapely.geometry as sg

AGENT_RADIUS = 15.0
GOAL_POSE = np.array([256.0, 256.0, np.pi / 4])
SUCCESS_COVERAGE = 0.95

# The two rectangles of gym-pusht's tee (scale 30, length 4), in body coordinates.
_BAR = np.array([[-60.0, 30.0], [60.0, 30.0], [60.0, 0.0], [-60.0, 0.0]])
_STEM = np.array([[-15.0, 30.0], [-15.0, 120.0], [15.0, 120.0], [15.0, 30.0]])
KEYPOINTS_LOCAL = np.concatenate([_BAR, _STEM])  # the 8 vertices gym-pusht's get_keypoints returns
# The outline of the union, counter-clockwise in body coordinates, for choosing contact points.
OUTLINE_LOCAL = np.array(
    [[-60.0, 0.0], [60.0, 0.0], [60.0, 30.0], [15.0, 30.0], [15.0, 120.0], [-15.0, 120.0], [-15.0, 30.0],
     [-60.0, 30.0]]
)


def rotation(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def to_world(local: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Body-frame points -> world points for a block pose (x, y, angle) of the body origin."""
    return local @ rotation(pose[2]).T + pose[:2]


def keypoints(pose: np.ndarray) -> np.ndarray:
    return to_world(KEYPOINTS_LOCAL, pose)


def keypoint_error(pose: np.ndarray, goal: np.ndarray = GOAL_POSE) -> float:
    """Mean distance of the 8 keypoints to their goal places: one smooth number for position and angle."""
    return float(np.linalg.norm(keypoints(pose) - keypoints(goal), axis=1).mean())


def block_shape(pose: np.ndarray) -> sg.MultiPolygon:
    """The T at `pose` as a shapely geometry (its two rectangles)."""
    return sg.MultiPolygon([sg.Polygon(to_world(_BAR, pose)), sg.Polygon(to_world(_STEM, pose))])


def coverage(pose: np.ndarray, goal: np.ndarray = GOAL_POSE) -> float:
    """Area of goal-T intersected with block-T over the goal area, as gym-pusht computes it."""
    goal_geom = block_shape(goal)
    return float(goal_geom.intersection(block_shape(pose)).area / goal_geom.area)
