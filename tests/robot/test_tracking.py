"""The tracking service answers poses on request; the planner reads its obstacles from it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motionnet.robot.errors import ProtocolError
from motionnet.robot.footsteps import FootstepLimits, violations
from motionnet.robot.planner import grid_from_snapshot, plan_from_tracking
from motionnet.robot.tracking import (
    Pose,
    TrackedObject,
    TrackingClient,
    TrackingServer,
    TrackingSnapshot,
)

WALL = TrackedObject("wall", Pose.from_yaw(1.0, 0.0, 0.0), (0.1, 0.6, 0.5))
CRATE = TrackedObject("crate", Pose.from_yaw(2.0, 0.8, math.radians(30)), (0.2, 0.2, 0.2))


class MovingScene:
    """A source that changes between requests, like a motion-capture system."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self) -> TrackingSnapshot:
        self.calls += 1
        robot = Pose.from_yaw(0.05 * self.calls, 0.0, math.radians(10))
        return TrackingSnapshot(0.01 * self.calls, robot, (WALL, CRATE))


def test_server_answers_every_request_with_a_fresh_pose() -> None:
    scene = MovingScene()
    with TrackingServer(scene) as server, TrackingClient(*server.address) as client:
        assert server.address[0] == "127.0.0.1"
        first, second = client.snapshot(), client.snapshot()
        assert first.robot.position[0] == pytest.approx(0.05)
        assert second.robot.position[0] == pytest.approx(0.10)
        assert second.robot.yaw == pytest.approx(math.radians(10))
        assert [o.name for o in second.obstacles] == ["wall", "crate"]
        assert second.obstacles[1] == CRATE
        crate = client.pose("crate")
        assert crate.yaw == pytest.approx(math.radians(30))
        with pytest.raises(ProtocolError, match="no tracked object named 'piano'"):
            client.pose("piano")
        assert server.requests == 4 and scene.calls == 4


def test_obstacles_rasterise_conservatively() -> None:
    snapshot = TrackingSnapshot(0.0, Pose((0.0, 0.0, 0.0)), (WALL,))
    grid = grid_from_snapshot(snapshot, (-1.0, -1.0, 3.0, 1.0), 0.05)
    assert grid.shape == (40, 80)
    rows, cols = np.nonzero(grid.blocked)
    xs = -1.0 + (cols + 0.5) * 0.05
    ys = -1.0 + (rows + 0.5) * 0.05
    # the wall spans x 0.9..1.1, y -0.6..0.6: blocked cells are those its box overlaps
    assert xs.min() == pytest.approx(0.875) and xs.max() == pytest.approx(1.125)
    assert ys.min() == pytest.approx(-0.625) and ys.max() == pytest.approx(0.625)
    assert grid.blocked.sum() == 6 * 26


def test_planner_reads_obstacles_from_the_tracking_service() -> None:
    scene = MovingScene()
    limits = FootstepLimits()
    with TrackingServer(scene) as server, TrackingClient(*server.address) as client:
        plan = plan_from_tracking(client, goal=(2.6, 0.0), bounds=(-0.5, -1.5, 3.0, 1.5),
                                  resolution=0.05, clearance=0.15, limits=limits)
    assert scene.calls == 1
    points = np.array(plan.path)
    assert points[0] == pytest.approx([0.075, 0.025])  # the robot's cell centre
    assert points[-1] == pytest.approx([2.625, 0.025])
    grid = grid_from_snapshot(scene(), (-0.5, -1.5, 3.0, 1.5), 0.05)
    samples = np.concatenate([a + np.linspace(0, 1, 40)[:, None] * (b - a)
                              for a, b in zip(points, points[1:], strict=False)])
    assert grid.distance_to_obstacles(samples).min() >= 0.15 - 1e-9  # around the wall
    assert abs(points[:, 1]).max() > 0.6
    assert violations(list(plan.footsteps), limits) == []
    assert plan.footsteps[0].yaw == pytest.approx(math.radians(10))
