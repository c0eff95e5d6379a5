import numpy as np

from data_tools.simulate.robot import Robot, RobotState
from data_tools.simulate.world import HAZARD_INDEX, HAZARDS, build_row, draw_field


def lane_with(kind, x, y=0.0, radius=0.12, height=0.2, drag=0.0):
    rng = np.random.default_rng(0)
    world = build_row(draw_field(rng), 20.0, 0.0, rng)  # hazard_scale 0: an empty lane
    hz = world.hazards
    i = HAZARD_INDEX[kind]
    for name, value in dict(kind=i, x=x, y=y, radius=radius, width=radius, angle=0.0,
                            height=height, drag=drag, rigid=HAZARDS[i].rigid, seed=0).items():
        setattr(hz, name, np.array([value]))
    hz.colour = np.zeros((1, 3), np.uint8)
    return world


def drive(world, steps=30, v=0.6):
    robot = Robot(RobotState(x=0.5, y=0.0, yaw=0.0), np.random.default_rng(0))
    robot.rng = np.random.default_rng(0)
    for _ in range(steps):
        contact = robot.advance(world, v, -2.0 * robot.state.y - robot.state.yaw, 1 / 3)
        if contact:
            return robot, contact
    return robot, None


def test_a_rock_in_the_lane_is_a_collision():
    robot, contact = drive(lane_with("rock", 3.0))
    assert contact is not None and contact.cause == "collision"
    assert 2.0 < robot.state.x < 3.0


def test_pebbles_are_driven_over():
    robot, contact = drive(lane_with("pebble", 3.0, radius=0.05, height=0.04, drag=0.02))
    assert contact is None and robot.state.x > 5.0


def test_deep_mud_holds_the_robot_back():
    robot, _ = drive(lane_with("mud", 2.0, radius=1.0, height=0.0, drag=0.95), steps=30)
    assert robot.state.x < 2.0


def test_steering_into_the_row_hits_the_stalks():
    world = lane_with("pebble", 30.0)
    robot = Robot(RobotState(x=0.5, y=0.0, yaw=0.4), np.random.default_rng(0))
    for _ in range(20):
        contact = robot.advance(world, 0.6, 0.0, 1 / 3)
        if contact:
            break
    assert contact is not None and contact.cause in ("hit_stalks", "left_row")
