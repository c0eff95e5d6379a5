"""Failure mechanisms with precursors, and occlusions caused by the situation or harmless."""

import numpy as np
import pytest

from data_tools.simulate import session
from data_tools.simulate import world as world_module
from data_tools.simulate.occlusion import OcclusionEvents, Situation
from data_tools.simulate.robot import BODY_HALF_WIDTH_M
from data_tools.simulate.session import MECHANISMS, LogSimulation, LogSpec
from data_tools.simulate.world import HAZARD_INDEX, HAZARDS, Hazards


def hazards(*items):
    """Hazards from (kind, x, y, radius, height, drag) tuples."""
    columns = {name: [] for name in ("kind", "x", "y", "radius", "width", "angle", "height",
                                     "drag", "rigid", "seed")}
    for kind, x, y, radius, height, drag in items:
        index = HAZARD_INDEX[kind]
        for name, value in dict(kind=index, x=x, y=y, radius=radius, width=radius, angle=0.0,
                                height=height, drag=drag, rigid=HAZARDS[index].rigid,
                                seed=index).items():
            columns[name].append(value)
    arrays = {name: np.array(values) for name, values in columns.items()}
    return Hazards(colour=np.full((len(items), 3), 90, np.uint8), **arrays)


def simulation(items=(), lodging=None, seed=0, length_m=30.0):
    """A row with no random hazards or lodging (hazard_scale 0; sudden slides keep their rate
    of 1 in 10,000 steps), then the given ones."""
    sim = LogSimulation(LogSpec("train", 0, 0, seed, 0.0, length_m, 10**6))
    world, rng = sim.world, np.random.default_rng(seed)
    if lodging is not None:
        world.lodging = np.array([lodging], dtype=float)
        world_module._lodge_stalks(world.stalks, world.lodging, rng)
    if items:
        world.hazards = hazards(*items)
    world.lidar_circles = world_module._lidar_circles(world.stalks, world.leaves, world.hazards,
                                                       rng)
    return sim


def first_run(sim):
    """The autonomous steps of the first run (up to and including its failure frame)."""
    run = []
    for step in sim.steps(render_manual=False):
        if not step.autonomous:
            break
        run.append(step)
        if step.failure:
            break
    return run


def lateral_m(step):
    return (0.5 - step.truth.distance_ratio) * world_module.ROW_SPACING_M


def test_a_lodged_row_drifts_the_robot_into_the_other_row_with_canopy_contact():
    run = first_run(simulation(lodging=(3.0, 25.0, 1.0, 0.45, 1.5)))
    last = run[-1]
    assert last.failure in ("hit_stalks", "left_row") and last.mechanism == "lodged_row"
    # The precursor: a drift away from the lodged (left) row over several frames, heading and
    # planning across the right row line ...
    lateral = np.array([lateral_m(step) for step in run[-12:]])
    assert np.all(np.diff(lateral[:-1]) < 0.01) and lateral[0] - lateral[-1] > 0.1
    for step in run[-5:]:
        heading, (x, y) = step.truth.heading_rad, step.plan[-1, :2]
        plan_end = lateral_m(step) + x * np.sin(heading) + y * np.cos(heading)
        assert heading < -0.05 and plan_end < -(world_module.LANE_HALF_WIDTH_M
                                                 - BODY_HALF_WIDTH_M)  # the body meets the row
    # ... and leaves of the canopy it pushes into on the sensors just before the failure.
    causes = {step.truth.camera_occlusion_cause for step in run[-5:]} | \
        {step.truth.lidar_occlusion_cause for step in run[-5:]}
    assert "canopy_contact" in causes
    assert not any("canopy_contact" in (s.truth.camera_occlusion_cause,
                                        s.truth.lidar_occlusion_cause) for s in run[:10])


def test_a_weak_pull_passes_close_to_the_row_without_failing():
    run = first_run(simulation(lodging=(3.0, 12.0, 1.0, 0.04, 1.5), length_m=16.0))
    assert not any(step.failure for step in run)
    assert min(lateral_m(step) for step in run) < -0.04


def test_harmless_total_occlusions_happen_in_clear_driving():
    run = first_run(simulation(seed=3, length_m=40.0))
    assert not any(step.failure for step in run)
    total = [s for s in run if s.truth.camera_occluded and s.truth.lidar_occluded]
    assert total, "no total occlusion in 40 m of clear driving"
    assert {s.truth.camera_occlusion_cause for s in total} == {"hanging_leaf"}
    assert all(abs(lateral_m(s)) < 0.08 for s in total)


def test_dense_weeds_are_seen_coming_then_cover_the_sensors_and_hold_the_robot():
    run = first_run(simulation([("dense_weeds", 5.0, 0.0, 0.38, 0.55, 0.95)]))
    last = run[-1]
    assert last.failure == "stuck" and last.mechanism == "weeds"
    distance = np.array([s.truth.obstacle_distance_m for s in run])
    approach = np.flatnonzero(distance < 2.5)
    assert approach.size >= 5 and distance[approach[0]] > distance[approach[4]]
    assert any(s.truth.camera_occlusion_cause == "weeds" for s in run[-5:])


def test_a_sparse_weed_clump_is_driven_through_not_around():
    """In about half the runs: the controller tells vegetation by its porosity, and a clump
    seen through a few beams often looks solid (then the robot slows to a creep, as before a
    blockage, or steers round it)."""
    driven_through = 0
    for seed in range(10):
        run = first_run(simulation([("weeds", 5.0, 0.0, 0.15, 0.25, 0.3)], length_m=12.0,
                                   seed=seed))
        approach = [s for s in run if 1.0 < s.truth.obstacle_distance_m < 2.0]
        driven_through += bool(approach) and not any(step.failure for step in run) \
            and all(float(s.plan[-1, 0]) > 3.0 for s in approach) \
            and all(abs(lateral_m(s)) < 0.1 for s in run)  # passing it would take 14 cm
    assert driven_through >= 4


def test_deep_mud_tilts_the_scan_onto_the_ground_before_the_robot_is_stuck():
    run = first_run(simulation([("mud", 3.0, 0.0, 1.2, 0.0, 0.97)]))
    assert run[-1].failure == "stuck" and run[-1].mechanism == "mud"
    from data_tools.simulate.lidar import BEAM_ANGLES

    ahead = np.abs(BEAM_ANGLES) < np.radians(10)
    centre = [float(np.median(np.where(np.isfinite(s.ranges[ahead]), s.ranges[ahead], 10.0)))
              for s in run]
    assert centre[0] > 5.0 and min(centre[-4:]) < 2.5  # the ground ahead, seen as the nose dips


def test_a_blocked_lane_is_crept_into_with_a_short_straight_plan():
    run = first_run(simulation([("rock", 6.0, 0.0, 0.3, 0.25, 0.0)]))
    assert run[-1].failure == "collision" and run[-1].mechanism == "blocked_lane"
    reach = [float(s.plan[-1, 0]) for s in run]
    assert reach[0] > 3.0 and all(r < 2.0 for r in reach[-5:])


def failures_with_one_slide(sim, monkeypatch, slide_after: int, failures: int):
    """The first ``failures`` failure frames, and the autonomous step they come at, of a log
    whose only sudden slide comes after its ``slide_after``-th autonomous step."""
    found, autonomous = [], 0
    for step in sim.steps(render_manual=False):
        autonomous += step.autonomous
        monkeypatch.setattr(session, "SLIP_RATE_PER_STEP", 1.0 if autonomous == slide_after
                            else 0.0)
        if step.failure:
            found.append((autonomous, step))
            if len(found) == failures:
                return found
    raise AssertionError(f"the log ended after {len(found)} failures")


def test_a_sudden_slide_into_the_row_is_a_slip_also_after_a_take_over(monkeypatch):
    monkeypatch.setattr(session, "SLIP_RATE_PER_STEP", 0.0)
    (first_at, first), (_, second) = failures_with_one_slide(simulation(), monkeypatch,
                                                             slide_after=10, failures=2)
    assert first_at <= 13 and first.failure == "hit_stalks" and first.mechanism == "slip"
    # The robot is put down still sliding and slides into the row again: the same slide.
    assert second.failure == "hit_stalks" and second.mechanism == "slip"


def test_a_run_into_the_row_that_nothing_explains_is_unexplained(monkeypatch):
    """A sudden turn, which no mechanism of the simulator makes: no slide, no lodged row, no
    manoeuvre, and the robot centred until then."""
    monkeypatch.setattr(session, "SLIP_RATE_PER_STEP", 0.0)
    sim = simulation()
    for index, step in enumerate(sim.steps(render_manual=False)):
        assert abs(lateral_m(step)) < 0.05 or index > 10
        if index == 10:
            sim.robot.state.yaw = 0.5
        if step.failure:
            break
    assert index <= 13 and step.failure == "hit_stalks" and step.mechanism == "unexplained"


@pytest.mark.parametrize("gap_m, expect_contact", [(-0.1, True), (0.2, False)])
def test_canopy_contact_depends_on_how_far_the_body_pushes_into_the_canopy(gap_m, expect_contact):
    events = OcclusionEvents(np.random.default_rng(0))
    causes = set()
    for _ in range(50):
        occlusion = events.step(Situation(canopy_gap_m=gap_m))
        causes |= {cover.cause for cover in (occlusion.lens, occlusion.lidar) if cover}
    assert ("canopy_contact" in causes) == expect_contact


def test_every_failure_names_a_known_mechanism(tiny_bags):
    import csv

    mechanisms = set()
    for path in tiny_bags.rglob("*.truth.csv"):
        with open(path, newline="") as handle:
            mechanisms |= {row["failure_mechanism"] for row in csv.DictReader(handle)}
    assert mechanisms - {""} and mechanisms - {""} <= set(MECHANISMS)
