"""The flight software's onboard loop: SensorFrame in, MotorCommand out, at 2 kHz.

Per tick: estimator (IMU and delayed motion capture) → perception (wingbeat statistics of
the two bus currents, ground / strike / gust detectors; with ``perception`` given) → at the
control rate (500 Hz) mission reference (with its navigation behaviours) and adaptive robust
controller → wing kinematics (V_s, δV, V_b, σ) → the drive waveform sampled for the next
tick. It sees sensor frames only, so it runs unchanged on a recorded log or a real robot.
"""

from __future__ import annotations

import numpy as np

from flapnav.flight.config import FlightParams
from flapnav.flight.control import AdaptiveRobustController
from flapnav.flight.estimator import Estimator
from flapnav.flight.events import CollisionEvent, Event, GroundEvent, GustEvent
from flapnav.flight.filters import wingbeat_rejection
from flapnav.flight.mission import Mission, Phase
from flapnav.flight.navigation import Obstacle, contact_reach_m
from flapnav.flight.perception import Perception
from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.frames import MotorCommand, SensorFrame

FLIGHT_COLUMNS = (
    "est_x_m",
    "est_y_m",
    "est_z_m",
    "est_vx_m_s",
    "est_vy_m_s",
    "est_vz_m_s",
    "est_position_std_m",
    "ref_x_m",
    "ref_y_m",
    "ref_z_m",
    "cmd_amplitude_v",
    "cmd_differential_v",
    "cmd_bias_v",
    "cmd_split",
    "phase",
    "arc_mass_kg",
    "arc_offset_v",
    "arc_disturbance_n",
    "arc_trim_x_n_m",
    "arc_trim_y_n_m",
    "arc_trim_z_n_m",
    "believed_ground_z_m",
    "clearance_estimate_m",
    "route_offset_m",
    "event_collision",
    "event_ground",
    "event_gust",
    "reference_clearance_chords",
)

REFERENCE_MAX_STD_M = 0.001  # the estimated height is a known clearance while this certain

_COL = {name: i for i, name in enumerate(FLIGHT_COLUMNS)}
_EVENTS = slice(_COL["event_collision"], _COL["event_gust"] + 1)


class FlightSoftware:
    """Estimator + mission + controller, stepped once per onboard tick."""

    def __init__(
        self,
        params: FlightParams,
        mission: Mission,
        perception: Perception | None = None,
    ) -> None:
        self.params = params
        self.mission = mission
        self.perception = perception
        self.events: list[Event] = []
        self.obstacles: list[Obstacle] = []
        self._last_estimate = None
        rates = params.rates
        self.tick_dt_s = 1.0 / rates.onboard_hz
        self.control_every = max(1, round(rates.onboard_hz / rates.control_hz))
        self.estimator = Estimator(params.estimator, gravity=params.model.gravity_m_s2)
        self.controller = AdaptiveRobustController(params)
        imu_hz = rates.onboard_hz / 2
        self._gyro_filter = wingbeat_rejection(
            params.model.flap_frequency_hz, imu_hz, 3, rates.rate_filter_hz
        )
        self.omega_body = np.zeros(3)
        self.kinematics = WingKinematics(0.0)
        self.reference = None
        self.row = np.full(len(FLIGHT_COLUMNS), np.nan)
        self._tick = 0
        self._rest: list[tuple[np.ndarray, np.ndarray]] = []
        self._calibrated = False

    def step(self, frame: SensorFrame) -> MotorCommand:
        est = self.estimator
        imu, mocap = est.on_frame(frame)
        if imu:
            self.omega_body = self._gyro_filter.step(frame.gyro_rad_s - est.x[10:13])
        if imu or mocap:
            self._log_estimate(frame.t_s)
        self.row[_EVENTS] = 0.0
        if self.perception is not None and self._calibrated:
            self._perceive(frame)
        if not self._calibrated:
            self._calibrate(frame)
        elif self._tick % self.control_every == 0 and est.ready:
            x = est.x
            self.reference = self.mission.update(frame.t_s, x[0:3])
            phase = self.mission.phase
            if self.mission.motors_off:
                self.kinematics = WingKinematics(0.0)
            else:
                # no altitude adaptation while the ground carries part of the weight, and
                # thrust before attitude there (control.py)
                airborne = phase not in (Phase.TAKEOFF, Phase.LAND)
                self.controller.adapting_altitude = airborne
                self.controller.attitude_first = airborne
                self.kinematics = self.controller.update(
                    self.reference, x[0:3], x[3:6], x[6:10], self.omega_body
                )
            self._log_decision()
        self._tick += 1
        left, right = wing_voltages(
            frame.t_s + self.tick_dt_s,
            self.params.model.flap_frequency_hz,
            self.kinematics,
            clip=False,
        )
        return MotorCommand(left, right)

    def _perceive(self, frame: SensorFrame) -> None:
        """Feed perception; hand its wingbeat reports and events to the mission.

        Wingbeats the mission flies at a known clearance (its two REFERENCE hovers)
        calibrate the in-flight reference (logged as ``reference_clearance_chords``, so that
        ``flapnav sense`` on the log does the same); before it, nothing is sensed; after it, every
        wingbeat is corrected by it first."""
        known = self.mission.reference_clearance_chords(frame.t_s)
        if known > 0.0 and self.estimator.position_std_m(frame.t_s) > REFERENCE_MAX_STD_M:
            known = 0.0  # a height not known to a small fraction of a chord: not used
        self.row[_COL["reference_clearance_chords"]] = known
        events = self.perception.update_frame(frame, known)
        if self.perception.sensed:
            estimate = self.perception.ground.estimate
            # the detector keeps its last estimate through wingbeats it could not read
            # (strike-like, out of range): only a fresh one is news for the terrain follower
            fresh = estimate if estimate is not self._last_estimate else None
            self._last_estimate = estimate
            self.mission.on_wingbeat(fresh)
            self._log_perception()
        # collision events held for the gyro go out on any sample, not only a wingbeat's
        for event in events:
            self.events.append(event)
            if isinstance(event, CollisionEvent):
                # logged as 1 + the direction's position in Direction (front = 1, ...)
                self.row[_COL["event_collision"]] = 1.0 + list(type(event.direction)).index(
                    event.direction
                )
                # where the struck spar was, from the stroke it is commanded now
                reach = contact_reach_m(event.direction, self.kinematics, self.params.model)
                obstacle = self.mission.on_collision(event, reach)
                if obstacle is not None:
                    self.obstacles.append(obstacle)
            elif isinstance(event, GroundEvent):
                self.row[_COL["event_ground"]] = 1.0
            elif isinstance(event, GustEvent):
                self.row[_COL["event_gust"]] = 1.0

    def _calibrate(self, frame: SensorFrame) -> None:
        """Stand still (motors off) and average the IMU to initialise its biases."""
        if frame.gyro_rad_s is not None and self.estimator.ready:
            self._rest.append((frame.gyro_rad_s, frame.accel_m_s2))
        if frame.t_s >= self.params.estimator.rest_calibration_s and self._rest:
            gyro = np.mean([g for g, _ in self._rest], axis=0)
            accel = np.mean([a for _, a in self._rest], axis=0)
            self.estimator.calibrate_at_rest(gyro, accel)
            self._calibrated = True

    # the log row is updated only where its inputs change (estimate at the IMU/mocap rate,
    # decisions at the control rate, perception per wingbeat): the row is copied every tick
    def _log_estimate(self, t_s: float) -> None:
        if self.estimator.ready:
            self.row[0:6] = self.estimator.x[0:6]
            self.row[6] = self.estimator.position_std_m(t_s)

    def _log_decision(self) -> None:
        row = self.row
        if self.reference is not None:
            row[7:10] = self.reference.position_m
        k = self.kinematics
        row[10], row[11], row[12], row[13] = k.amplitude_v, k.differential_v, k.bias_v, k.split
        row[14] = float(self.mission.phase)
        row[15:21] = self.controller.memory[0:6]  # adapted (m, V_0, d) and trims
        row[_COL["believed_ground_z_m"]] = self.mission.ground_z()
        row[_COL["route_offset_m"]] = self.mission.avoider.offset_m

    def _log_perception(self) -> None:
        estimate = self._last_estimate
        self.row[_COL["clearance_estimate_m"]] = (
            np.nan if estimate is None or estimate.clearance_m is None else estimate.clearance_m
        )
