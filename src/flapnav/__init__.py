"""flapnav: flapping-wing robot simulator and wing-loading flight software."""

from importlib.metadata import version as _version

__version__ = _version("flapnav")
