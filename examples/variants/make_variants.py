"""Write the variant worlds of this folder: the built-in scenarios with other slopes, risers,
wall offsets and corridor shapes (``python examples/variants/make_variants.py``).

Each variant keeps the built-in's mission and changes one thing, so a flight of it shows
whether what works on the built-in carries over to a world the flight software was not
tuned on.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).parent
MISSION = """
[mission]
start = {start}
goal = {goal}
{waypoints}cruise_speed = 0.10
clearance_chords = 3.3
time_limit_s = {limit}
"""


def box(name: str, center, size, euler=None) -> str:
    text = f'\n[[box]]\nname = "{name}"\ncenter = [{", ".join(f"{c:.6f}" for c in center)}]\n'
    text += f"size = [{', '.join(f'{s:.6f}' for s in size)}]\n"
    if euler is not None:
        text += f"euler_deg = [{', '.join(f'{e:.1f}' for e in euler)}]\n"
    return text


def header(name: str, description: str) -> str:
    return f'name = "{name}"\ndescription = """\\\n{description}"""\nfloor = true\n'


def ramp(slope_deg: float) -> str:
    """The terrain flight with the 1 ft ramp at another slope (plank 1 cm thick)."""
    a, length, thick, x0 = math.radians(slope_deg), 0.3048, 0.01, -0.20
    x1, top = x0 + length * math.cos(a), length * math.sin(a)
    mid = ((x0 + x1) / 2, 0.0, top / 2)
    center = (mid[0] + thick / 2 * math.sin(a), 0.0, mid[2] - thick / 2 * math.cos(a))
    text = header(
        f"terrain-{slope_deg:g}deg",
        f"The terrain flight with the 1 ft ramp at {slope_deg:g} degrees (top {top:.3f} m).",
    )
    text += box("ramp", center, (length, 0.6, thick), (0.0, -slope_deg, 0.0))
    text += box("ramp-top", ((x1 + 0.20) / 2, 0.0, top / 2), (0.20 - x1, 0.6, top))
    return text + MISSION.format(start="[-0.35, 0.0]", goal="[0.35, 0.0]", waypoints="", limit=60.0)


def stairs(riser_m: float) -> str:
    text = header(
        f"stairs-{100 * riser_m:g}cm",
        f"The stairs with {100 * riser_m:g} cm risers (three steps, 0.10 m treads).",
    )
    text += box("step-1", (-0.10, 0.0, riser_m / 2), (0.10, 0.6, riser_m))
    text += box("step-2", (0.0, 0.0, riser_m), (0.10, 0.6, 2 * riser_m))
    text += box("step-3", (0.25, 0.0, 1.5 * riser_m), (0.40, 0.6, 3 * riser_m))
    return text + MISSION.format(start="[-0.35, 0.0]", goal="[0.35, 0.0]", waypoints="", limit=60.0)


def wall(name: str, offset_m: float, width_m: float) -> str:
    text = header(
        name,
        f"The wall flight with a {width_m:g} m wide wall centred {offset_m:+g} m off the line.",
    )
    text += box("wall", (0.0, offset_m, 0.3048), (0.02, width_m, 0.6096))
    return text + MISSION.format(start="[-0.35, 0.0]", goal="[0.35, 0.0]", waypoints="", limit=60.0)


def corridor(width_m: float, turn: float) -> str:
    """The corridor (turn +1 left as built in, -1 right) at another width."""
    h, t, tall = width_m / 2, 0.02, 0.3048
    s = turn
    name = f"corridor-{width_m:g}m-{'left' if turn > 0 else 'right'}"
    text = header(
        name, f"The corridor {width_m:g} m wide, turning {'left' if turn > 0 else 'right'}."
    )
    text += box("back-wall", (-0.21, 0.0, tall / 2), (t, 2 * h + 2 * t, tall))
    x_far = 0.6 + h + t
    text += box(
        "outer-wall-x", ((-0.22 + x_far) / 2, -s * (h + t / 2), tall / 2), (x_far + 0.22, t, tall)
    )
    x_in = 0.6 - h
    text += box(
        "inner-wall-x", ((-0.22 + x_in) / 2, s * (h + t / 2), tall / 2), (x_in + 0.22, t, tall)
    )
    y0 = -(h + t)
    text += box(
        "outer-wall-y", (0.6 + h + t / 2, s * (y0 + 0.8) / 2, tall / 2), (t, 0.8 - y0, tall)
    )
    text += box("inner-wall-y", (0.6 - h - t / 2, s * (h + 0.8) / 2, tall / 2), (t, 0.8 - h, tall))
    text += box("platform", (0.30, 0.0, 0.0075), (0.20, 2 * h, 0.015))
    text += MISSION.format(
        start="[0.0, 0.0]",
        goal=f"[0.6, {0.6 * s:.1f}]",
        waypoints="waypoints = [[0.6, 0.0]]\n",
        limit=90.0,
    )
    return text + "\n[[mocap_dropout]]\nstart_s = 18.0\nduration_s = 2.0\n"


VARIANTS = {
    "terrain-10deg.toml": ramp(10.0),
    "terrain-15deg.toml": ramp(15.0),
    "stairs-1cm.toml": stairs(0.01),
    "stairs-2cm.toml": stairs(0.02),
    "wall-offset-left.toml": wall("wall-offset-left", 0.10, 0.3048),
    "wall-wide.toml": wall("wall-wide", 0.0, 0.45),
    "corridor-right.toml": corridor(0.3048, -1.0),
    "corridor-narrow.toml": corridor(0.25, 1.0),
    "corridor-wide.toml": corridor(0.40, 1.0),
}

if __name__ == "__main__":
    for name, text in VARIANTS.items():
        (HERE / name).write_text(text)
        print(HERE / name)
