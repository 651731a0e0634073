"""In-flight referencing: a robot unlike the nominal one reads the stand's curves right."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.ground import GroundDetector
from flapnav.flight.mission import Mission, Phase
from flapnav.flight.reference import FlightReference
from flapnav.flight.wingbeat import HalfStroke, HalfStrokeStats, Wing, WingbeatStats, WingStats

GROUND, BOUNDS = GroundCalibration.default(), WallBounds.default()
FAR = max(GROUND.clearances_chords)


def wingbeat(index: int, volts: float, clearance: float, scale: float, depth: float):
    """A wingbeat of a robot whose current is ``scale`` × the stand's, with ``depth`` × its
    ground-effect dip, at ``clearance`` c̄."""
    wings = []
    for wing in Wing:
        far = GROUND.current_at_a(wing, volts, FAR)
        here = GROUND.current_at_a(wing, volts, clearance)
        mean = scale * (far - depth * (far - here))
        halves = [
            HalfStrokeStats(mean * BOUNDS.half(wing, h).free_at_a(volts) / here, mean, 0.0147)
            for h in HalfStroke
        ]
        wings.append(WingStats(index / 34, (index + 1) / 34, mean, *halves, volts, 0.0))
    return WingbeatStats(index, (index + 1) / 34, *wings)


def two_hovers(scale: float, depth: float) -> FlightReference:
    """The protocol's reference: 30 wingbeats at 5.5 c̄, then 30 at 3.3 c̄, at 10.5 V."""
    reference = FlightReference(GROUND, BOUNDS)
    for k in range(60):
        clearance = 5.5 if k < 30 else 3.3
        reference.add(wingbeat(k, 10.5, clearance, scale, depth), clearance)
    return reference


@pytest.mark.parametrize(("scale", "depth"), [(1.0, 1.0), (0.94, 1.6), (1.05, 0.6)])
def test_two_hovers_at_known_clearances_recover_scale_and_depth(scale, depth) -> None:
    reference = two_hovers(scale, depth)
    assert reference.cycle_scale == pytest.approx([scale, scale], rel=0.01)
    assert reference.depth_gain == pytest.approx([depth, depth], rel=0.05)
    # corrected, the robot's wingbeats read as the stand's: the clearance comes out right
    for clearance in (2.8, 3.3, 3.9):
        detector = GroundDetector(GROUND)
        for j in range(40):
            detector.update(reference.correct(wingbeat(j, 10.5, clearance, scale, depth)))
        assert detector.estimate.clearance_chords == pytest.approx(clearance, abs=0.1)


def test_a_far_field_hold_alone_leaves_the_depth_nominal() -> None:
    reference = FlightReference(GROUND, BOUNDS)
    for k in range(30):
        reference.add(wingbeat(k, 12.0, 5.5, 0.97, 1.0), 5.5)
    assert reference.depth_gain == pytest.approx([1.0, 1.0], abs=0.02)
    assert reference.cycle_scale == pytest.approx([0.97, 0.97], rel=0.01)


def test_mission_marks_only_its_two_settled_hovers_as_known_clearances() -> None:
    from flapnav.experiments.flight import FlightOptions, mission_plan
    from flapnav.world import load_world

    plan = mission_plan(load_world("hover"), FlightOptions(sense=True))
    mission = Mission(plan)
    rest = np.array([0.0, 0.0, plan.rest_stroke_plane_m - plan.stroke_plane_offset_m])
    position, dt, t = rest.copy(), 0.002, 0.0
    marks = []
    while t < 20.0 and mission.phase not in (Phase.GROUND_SEARCH, Phase.HOVER):
        reference = mission.update(t, position)
        position = reference.position_m.copy()  # a perfect follower
        marks.append((t, mission.phase, mission.reference_clearance_chords(t), position[2]))
        t += dt
    known = [(h, z) for _, phase, h, z in marks if phase == Phase.REFERENCE and h > 0]
    unknown = [h for _, phase, h, _ in marks if phase == Phase.REFERENCE and h == 0.0]
    outside = [h for _, phase, h, _ in marks if phase != Phase.REFERENCE]
    assert all(math.isnan(h) for h in outside)
    assert len(unknown) > 0  # settling and the descent are neither referenced nor sensed
    heights = np.array([h for h, _ in known])
    top, bottom = plan.terrain.search_clearance_chords, plan.clearance_m / plan.chord_m
    assert np.sum(np.isclose(heights, top, atol=0.01)) > 400  # ≥ 0.8 s at 2 ms
    assert np.sum(np.isclose(heights, bottom, atol=0.01)) > 400
    assert np.all(np.isclose(heights, top, atol=0.01) | np.isclose(heights, bottom, atol=0.01))


@pytest.mark.parametrize(("scale", "depth"), [(0.94, 1.6), (1.05, 0.6)])
def test_a_carried_depth_gain_and_the_lower_hover_alone_recover_a_drifted_scale(
    scale, depth
) -> None:
    """A later flight of the same robot: its depth gain carried from the first flight's
    two hovers, its current 3 % lower (the scale drifts), referenced at 3.3 c̄ alone."""
    from flapnav.flight.reference import CarriedDepth

    first = two_hovers(scale, depth)
    carried = CarriedDepth.of(first)
    assert carried.wingbeats == 60
    later = FlightReference(GROUND, BOUNDS, carried=carried)
    for j in range(30):
        later.add(wingbeat(j, 10.5, 3.3, 0.97 * scale, depth), 3.3)
    assert later.depth_gain == pytest.approx(first.depth_gain, rel=0.02)
    assert later.cycle_scale == pytest.approx([0.97 * scale] * 2, rel=0.01)
    assert CarriedDepth.of(later) == carried  # the lower hover does not measure the depth
    uncarried = FlightReference(GROUND, BOUNDS)
    for j in range(30):
        uncarried.add(wingbeat(j, 10.5, 3.3, 0.97 * scale, depth), 3.3)
    assert uncarried.depth_gain[0] != pytest.approx(depth, rel=0.02)  # k = 1 would be wrong


def test_a_mission_with_its_depth_carried_references_at_the_clearance_only() -> None:
    """No far-field hover and no descent: the climb ends at the mission clearance, which is
    marked for the referenced time of one hover, and the phase is over in reference_s."""
    from dataclasses import replace

    from flapnav.experiments.flight import FlightOptions, mission_plan
    from flapnav.world import load_world

    plan = replace(mission_plan(load_world("hover"), FlightOptions(sense=True)), depth_carried=True)
    mission = Mission(plan)
    rest = np.array([0.0, 0.0, plan.rest_stroke_plane_m - plan.stroke_plane_offset_m])
    position, dt, t = rest.copy(), 0.002, 0.0
    marks, entered = [], None
    while t < 20.0 and mission.phase not in (Phase.GROUND_SEARCH, Phase.HOVER):
        reference = mission.update(t, position)
        position = reference.position_m.copy()  # a perfect follower
        if mission.phase == Phase.REFERENCE:
            entered = t if entered is None else entered
            marks.append(mission.reference_clearance_chords(t))
        t += dt
    heights = np.array([h for h in marks if h > 0])
    bottom = plan.clearance_m / plan.chord_m
    assert np.all(np.isclose(heights, bottom, atol=0.01))
    settle, hold = plan.terrain.settle_s, plan.terrain.reference_s
    assert heights.size * dt == pytest.approx(hold - settle, abs=0.01)
    assert len(marks) * dt == pytest.approx(hold, abs=0.01)
