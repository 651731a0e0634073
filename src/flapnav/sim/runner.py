"""The one stepping loop: every run of the plant (flight, stand, calibration, trials, bench,
the Gymnasium environments) steps it through :class:`Runner`.

Each tick the plant holds the command for one onboard tick and returns its sensor frame;
the controller turns that frame into the next tick's command (the flight software, the
stand's open-loop cosine, an agent's action); then the ``after`` hook sees the frame (log a
row, count, check for a crash) and may end the run by returning something true. Stop
signals arrive as exceptions (:mod:`flapnav.stopping`): the caller decides what a stopped
run keeps.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import count
from typing import TYPE_CHECKING, Any

from flapnav.frames import MotorCommand, SensorFrame

if TYPE_CHECKING:
    from flapnav.sim.plant import Plant

Control = Callable[[SensorFrame], MotorCommand]
After = Callable[[SensorFrame], Any]
PROGRESS_TICKS = 2000  # a progress report once per simulated second at the 2 kHz onboard rate


class Runner:
    """Steps ``plant`` under ``control``. ``ticks``: the ticks the last :meth:`run` began,
    the one an exception (a stop signal) interrupted included."""

    __slots__ = ("control", "plant", "ticks")

    def __init__(self, plant: Plant, control: Control) -> None:
        self.plant = plant
        self.control = control
        self.ticks = 0

    def run(
        self,
        command: MotorCommand,
        ticks: int | None = None,
        *,
        after: After | None = None,
        progress: Callable[[int], object] | None = None,
        progress_ticks: int = PROGRESS_TICKS,
    ) -> Any:
        """Hold ``command`` for the first tick, then the controller's, for ``ticks`` ticks
        (None: until ``after`` ends the run). The controller answers every frame, the last
        included, before ``after`` sees it; a true return of ``after`` ends the run and is
        returned (None when the ticks ran out). ``progress`` gets the tick number before
        every ``progress_ticks``-th tick."""
        step, control = self.plant.step, self.control
        tick = 0
        try:
            for tick in count(1) if ticks is None else range(1, ticks + 1):
                if progress is not None and tick % progress_ticks == 0:
                    progress(tick)
                frame = step(command)
                command = control(frame)
                if after is not None and (end := after(frame)):
                    return end
            return None
        finally:
            self.ticks = tick
