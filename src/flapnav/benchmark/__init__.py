"""The benchmark of generated tight-space worlds (``docs/benchmark.md``).

:mod:`~flapnav.benchmark.generate` draws worlds of each :class:`WorldKind` from documented
ranges, :mod:`~flapnav.benchmark.flyable` checks that a robot could fly them in principle,
:mod:`~flapnav.benchmark.score` scores a flight from its ``map.json`` and ``log.parquet``
against the world's geometry (sharing no code with the flight software's own metrics), and
:mod:`~flapnav.benchmark.run` flies a split of worlds through the sweep's executor.
"""
