"""flapnav: flapping-wing robot simulator and wing-loading flight software.

The Python API (:mod:`flapnav.api`: ``fly``, ``stand``, ``calibrate_ground``,
``calibrate_wall``, ``sweep``, ``sense``, ``strikes``, ``report``, ``video``) is available
here and imported on first use. With Gymnasium installed, importing flapnav registers the
environments ``flapnav/Hover-v0`` and ``flapnav/Corridor-v0`` (:mod:`flapnav.envs`, loaded
only when one is made).
"""

from importlib.metadata import version as _version
from typing import Any as _Any

__version__ = _version("flapnav")

# the Python API's functions (flapnav.api), one per command
API_FUNCTIONS = (
    "calibrate_flight",
    "calibrate_ground",
    "calibrate_wall",
    "fly",
    "report",
    "sense",
    "stand",
    "strikes",
    "sweep",
    "video",
)
GYM_ENVS = {
    "flapnav/Hover-v0": "flapnav.envs:HoverEnv",
    "flapnav/Corridor-v0": "flapnav.envs:CorridorEnv",
}


def __getattr__(name: str) -> _Any:
    if name in API_FUNCTIONS:
        from flapnav import api

        return getattr(api, name)
    raise AttributeError(f"module 'flapnav' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *API_FUNCTIONS})


def _register_gym_envs() -> None:
    try:
        import gymnasium
    except ImportError:
        return
    for env_id, entry_point in GYM_ENVS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


_register_gym_envs()
