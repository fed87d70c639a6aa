"""Feet, support polygon and the COM target the balance controller steers toward.

Thesis 4.3.1: the toe-heel ratio places the COM along the foot (1 at the toes, 0.5 midway); the
stance-swing ratio places it sideways: 0 midway between the feet, 0.5 over the stance foot's
centre line, 1 at the stance foot's outer edge.
"""

from __future__ import annotations

import numpy as np

from .frames import heading_matrix

CONTACT_FORCE_THRESHOLD = 1.0  # N


class SupportGeometry:
    """Reads foot boxes from the simulation; every point is in world coordinates."""

    def __init__(self, sim) -> None:
        self.sim = sim
        model = sim.model
        self.feet = {}
        for foot in sim.character.feet:
            body_id = sim.index.body_id(foot.name)
            geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body_id]
            self.feet[foot.name] = (body_id, geoms)

    def heading_matrix(self) -> np.ndarray:
        return heading_matrix(self.sim.data.xquat[self.sim.index.root_id])

    def foot_corners(self, foot: str) -> np.ndarray:
        """The bottom corners of a foot's geoms in world coordinates (n, 3)."""
        data, model = self.sim.data, self.sim.model
        _, geoms = self.feet[foot]
        corners = []
        for g in geoms:
            size = model.geom_size[g]
            centre = data.geom_xpos[g]
            rot = data.geom_xmat[g].reshape(3, 3)
            if model.geom_type[g] == 6:  # box
                local = np.array([[sx * size[0], sy * size[1], -size[2]]
                                  for sx in (-1, 1) for sy in (-1, 1)])
            else:
                radius = size[0]
                half = size[1] if model.geom_type[g] == 3 else 0.0
                local = np.array([[0, 0, half + radius], [0, 0, -half - radius]])
            corners.append(centre + local @ rot.T)
        return np.concatenate(corners)

    def foot_extent(self, foot: str, body_id: int) -> tuple[float, float, float]:
        """Heel and toe distance from the ankle along the foot, and half the foot's width.

        Measured in the foot's own frame, so it holds whatever the current pose.
        """
        data = self.sim.data
        corners = self.foot_corners(foot)
        rot = data.xmat[body_id].reshape(3, 3)
        local = (corners - data.xpos[body_id]) @ rot
        heel = max(-float(local[:, 0].min()), 0.0)
        toe = max(float(local[:, 0].max()), 0.0)
        return heel, toe, 0.5 * float(local[:, 1].max() - local[:, 1].min())

    def foot_axis_points(self, foot: str) -> tuple[np.ndarray, np.ndarray]:
        """Heel and toe points (bottom centre, back and front) of a foot, along its x axis."""
        body_id, _ = self.feet[foot]
        corners = self.foot_corners(foot)
        forward = self.sim.data.xmat[body_id].reshape(3, 3)[:, 0]
        along = corners @ forward
        centre = corners.mean(axis=0)
        heel = centre + (along.min() - centre @ forward) * forward
        toe = centre + (along.max() - centre @ forward) * forward
        return heel, toe

    def com_target(self, stance: str, toe_heel_ratio: float, stance_swing_ratio: float):
        """World point whose floor projection the balance controller brings the COM to."""
        sim = self.sim
        com = sim.data.subtree_com[sim.index.root_id]
        if len(self.feet) < 2 or stance == "none":
            return com.copy()
        names = list(self.feet)
        left = next((n for n in names if n.lower().startswith("left")), names[0])
        right = next((n for n in names if n.lower().startswith("right")), names[1])
        points = {}
        for name in (left, right):
            heel, toe = self.foot_axis_points(name)
            points[name] = heel + toe_heel_ratio * (toe - heel)
        if stance == "double":
            target = 0.5 * (points[left] + points[right])
        else:
            stance_foot, other = (left, right) if stance == "left" else (right, left)
            heading = self.heading_matrix()
            side = heading[:, 1] if stance == "left" else -heading[:, 1]
            mid = 0.5 * (points[left] + points[right])
            centre = points[stance_foot]
            corners = self.foot_corners(stance_foot)
            outer = centre + side * ((corners @ side).max() - centre @ side)
            ratio = float(np.clip(stance_swing_ratio, 0.0, 1.0))
            lateral_mid = (mid - centre) @ side
            lateral_outer = (outer - centre) @ side
            if ratio <= 0.5:
                lateral = lateral_mid * (1.0 - 2.0 * ratio)
            else:
                lateral = lateral_outer * (2.0 * ratio - 1.0)
            target = centre + lateral * side
        target = target.copy()
        target[2] = com[2]
        return target

    def support_polygon(self) -> np.ndarray:
        """Convex hull (counter-clockwise, (n, 2)) of the corners of feet touching the ground."""
        forces = self.sim.foot_forces()
        points = [self.foot_corners(f)[:, :2] for f in self.feet
                  if forces.get(f, 0.0) > CONTACT_FORCE_THRESHOLD]
        if not points:
            return np.zeros((0, 2))
        return convex_hull(np.concatenate(points))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain; counter-clockwise, no repeated first point."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def point_in_polygon(point, polygon: np.ndarray, margin: float = 0.0) -> bool:
    """True when a 2D point lies inside a counter-clockwise convex polygon (grown by margin)."""
    if len(polygon) < 3:
        return False
    x, y = point[0], point[1]
    n = len(polygon)
    for i in range(n):
        ax, ay = polygon[i]
        bx, by = polygon[(i + 1) % n]
        edge = np.hypot(bx - ax, by - ay)
        if edge < 1e-12:
            continue
        if ((bx - ax) * (y - ay) - (by - ay) * (x - ax)) / edge < -margin:
            return False
    return True
