"""Importing this module warms the importing process; the executor's fork server does.

On its first import it flies one 50 ms sensing flight of the ``hover`` world into a temporary
folder, so that MuJoCo, the plant's compiled tick, the aerodynamics callback and the flight
software's and perception's compiled functions are loaded and compiled once; every worker
forked from the server inherits them (:func:`flapnav.experiments.executor.worker_context`).
"""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

WARM_UP_FLIGHT_S = 0.05


def warm_up() -> None:
    """Fly the short flight. A failure only costs the workers their warm start (each then
    compiles what it needs itself), so it is swallowed."""
    with contextlib.suppress(Exception), tempfile.TemporaryDirectory() as tmp:
        from flapnav.experiments.flight import FlightOptions, fly
        from flapnav.world import load_world

        options = FlightOptions(time_limit_s=WARM_UP_FLIGHT_S, sense=True, figures=False)
        fly(load_world("hover"), Path(tmp) / "warm-up", options)


warm_up()
