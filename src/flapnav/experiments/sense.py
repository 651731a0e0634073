"""``flapnav sense``: the flight software's perception run on a recording.

The recording (a CSV from a real robot or a flight's ``log.parquet``,
:mod:`flapnav.recorded`) is fed sample by sample to the same
:class:`~flapnav.flight.perception.Perception` object that runs online. Writes
``events.json`` (a list of ``{"t": .., "kind": "collision" | "ground" | "gust", ...}``:
``direction`` for collisions, the clearance estimate for ground events, the side the wind
blows from for gusts; :func:`~flapnav.flight.events.event_json`), ``perception.toml`` (the
perception parameters it ran with), ``sense_currents.png`` (currents per wingbeat with the
thresholds and bounds, events marked) and ``sense_clearance.png`` (the continuous
clearance estimate). The recording is read and checked before anything is written. A
recording with a ``reference_clearance_chords`` column (a flight log has one) is referenced
to the flying robot on those samples first, as in flight.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flapnav.experiments import perception_figures as figures
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.direction import DirectionModel
from flapnav.flight.events import Event, event_json
from flapnav.flight.inflight import FlightModel
from flapnav.flight.navigation import TerrainParams
from flapnav.flight.perception import Perception, WingbeatRecord
from flapnav.flight.perception_params import PERCEPTION_FILE, PerceptionParams, write_perception
from flapnav.flight.reference import FlightReference, pad_marks
from flapnav.logs import write_json_atomic
from flapnav.params import RobotParams, rest_stroke_plane_height_m
from flapnav.recorded import REFERENCE_COLUMN, Recording, read_recording
from flapnav.rundir import claim_output_dir

# the mission's reference protocol, whose lower hover a recording's marks end with
TERRAIN = TerrainParams()


@dataclass(frozen=True)
class SenseResult:
    events: list[Event]
    records: list[WingbeatRecord]
    samples: int
    rate_hz: float
    skipped_wingbeats: int
    files: list[Path]


def replay(
    recording: Recording,
    ground: GroundCalibration,
    bounds: WallBounds,
    flight_model: FlightModel | None = None,
    mounted: bool = False,
    direction_model: DirectionModel | None = None,
    params: PerceptionParams | None = None,
) -> Perception:
    """A recording fed sample by sample to a recording :class:`Perception` (referenced to
    the flying robot where the recording says so), as in flight; ``mounted``: recorded on a
    test stand; ``direction_model``: the collision events' judge; ``params``: what it is
    tuned by (:class:`Perception`). A recording without known-clearance marks is marked from
    its own take-off first (:func:`with_pad_marks`)."""
    params = params or PerceptionParams()
    recording = with_pad_marks(recording, params)
    referenced = recording.has_reference
    reference = FlightReference(ground, bounds, params.reference) if referenced else None
    perception = Perception(
        ground,
        bounds,
        reference=reference,
        flight_model=flight_model,
        record=True,
        mounted=mounted,
        direction_model=direction_model,
        params=params,
    )
    update = perception.update
    for row in recording.rows():
        update(*row)
    perception.flush()
    return perception


def with_pad_marks(recording: Recording, params: PerceptionParams | None = None) -> Recording:
    """A recording with motion capture and no known-clearance marks, marked from its own
    take-off over the pad (:func:`~flapnav.flight.reference.pad_marks`, with the design
    robot's geometry, the mission's referenced time at its lower hover and
    ``params.reference``); any other as it is."""
    if recording.has_reference or not recording.has_mocap:
        return recording
    design = RobotParams()
    c = recording.columns
    mocap = np.column_stack((c["mocap_x_m"], c["mocap_y_m"], c["mocap_z_m"]))
    drive = np.maximum(np.abs(c["voltage_left_v"]), np.abs(c["voltage_right_v"]))
    marks = pad_marks(
        recording.t_s,
        drive,
        mocap,
        rest_stroke_plane_height_m(design),
        design.wing.mean_chord_m,
        lower_hold_s=TERRAIN.reference_s - TERRAIN.settle_s,
        params=(params or PerceptionParams()).reference,
    )
    return replace(recording, columns={**c, REFERENCE_COLUMN: marks})


def sense(
    path: str | Path,
    out_dir: str | Path,
    *,
    ground: GroundCalibration | None = None,
    bounds: WallBounds | None = None,
    mounted: bool = False,
    params: PerceptionParams | None = None,
) -> SenseResult:
    """Run perception over the recording at ``path``; write ``out_dir`` (see the module);
    ``mounted``: recorded on a test stand (strikes judged by the fitted classifier);
    ``params``: what perception is tuned by (default: the package's)."""
    params = params or PerceptionParams()
    recording = read_recording(path)
    ground = ground or GroundCalibration.default()
    bounds = bounds or WallBounds.default()
    judge = None if mounted else DirectionModel.default()
    perception = replay(
        recording, ground, bounds, mounted=mounted, direction_model=judge, params=params
    )
    out = claim_output_dir(out_dir, "sense")
    events = list(perception.events)
    write_json_atomic(out / "events.json", [event_json(e) for e in events])
    write_perception(params, out / PERCEPTION_FILE)
    records = perception.history or []
    files = [
        out / "events.json",
        out / PERCEPTION_FILE,
        figures.sense_currents(records, events, ground, bounds, out / "sense_currents.png"),
        figures.sense_clearance(records, events, out / "sense_clearance.png"),
    ]
    return SenseResult(
        events,
        records,
        recording.samples,
        recording.rate_hz,
        perception.skipped_wingbeats,
        files,
    )
