"""Fit of the ground-effect factors to tabulated targets (``flapnav calibrate ground-effect``).

The targets (``flapnav/data/ground_effect_targets.csv``; its ``#`` header states the sources)
give, against clearance in chords, each wing's force factor along the surface normal and in
the surface plane at fixed wing kinematics. Each factor is modelled as 1 + taper(h̃)·Σ_j
a_j·b((h̃ − c_j)/w) on fixed Gaussian centres (see ``GroundEffectParams``); the weights a_j
are the ridge-regularised least-squares solution, linear in a, so the fit is unique and
rerunnable. The result is the JSON that ``GroundEffectParams`` ships as its defaults.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BASIS_FIRST_CHORDS = 1.0  # lowest centre: below the stand's 1.5 c̄, so the fit spans it
BASIS_SPACING_CHORDS = 0.5  # half the 2-4 c̄ band's quarter: resolves a 3.3 c̄ peak
BASIS_COUNT = 10  # centres 1.0 ... 5.5 c̄
BASIS_WIDTH_CHORDS = 0.5  # one spacing: smooth between centres
FADE_START_CHORDS = 5.5
FADE_END_CHORDS = 6.5  # exactly far field beyond (lit: no effect beyond ~5 c̄)
RIDGE = 1e-4  # per weight, against the ill-conditioning of overlapping bumps


@dataclass(frozen=True)
class GroundTargets:
    """Tabulated targets: clearances (c̄), the two factors, and the table's source text."""

    clearance_chords: np.ndarray
    normal_factor: np.ndarray
    tangential_factor: np.ndarray
    source: str


def read_targets(path: str | Path) -> GroundTargets:
    """The target table: ``#`` lines are its source, then a CSV header and rows."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    source = " ".join(line.lstrip("#").strip() for line in lines if line.startswith("#"))
    rows = [line for line in lines if line.strip() and not line.startswith("#")]
    header = [c.strip() for c in rows[0].split(",")]
    wanted = ("clearance_chords", "normal_factor", "tangential_factor")
    if tuple(header) != wanted:
        raise ValueError(f"{path}: the header must be {','.join(wanted)}, not {rows[0]!r}")
    table = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    return GroundTargets(table[:, 0], table[:, 1], table[:, 2], source)


def taper(h_chords: np.ndarray, start: float, end: float) -> np.ndarray:
    """1 below ``start``, 0 beyond ``end``, a smoothstep between."""
    s = np.clip((np.asarray(h_chords) - start) / (end - start), 0.0, 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


def design_matrix(h_chords: np.ndarray) -> np.ndarray:
    """taper(h̃)·b((h̃ − c_j)/w) for each clearance (rows) and centre (columns)."""
    h = np.asarray(h_chords, dtype=float)[:, None]
    centres = BASIS_FIRST_CHORDS + BASIS_SPACING_CHORDS * np.arange(BASIS_COUNT)[None, :]
    bumps = np.exp(-0.5 * ((h - centres) / BASIS_WIDTH_CHORDS) ** 2)
    return taper(h, FADE_START_CHORDS, FADE_END_CHORDS) * bumps


def fit_weights(h_chords: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """Ridge least-squares weights of one factor."""
    a = design_matrix(h_chords)
    lhs = a.T @ a + RIDGE * np.eye(a.shape[1])
    return np.linalg.solve(lhs, a.T @ (np.asarray(factor) - 1.0))


def factor_of(weights: np.ndarray, h_chords: np.ndarray) -> np.ndarray:
    """The fitted factor at ``h_chords``."""
    return 1.0 + design_matrix(h_chords) @ np.asarray(weights)


def fit_ground_effect(targets_path: str | Path, command: str) -> dict:
    """The shipped fit (JSON-ready) of the table at ``targets_path``."""
    targets = read_targets(targets_path)
    h = targets.clearance_chords
    normal = fit_weights(h, targets.normal_factor)
    tangential = fit_weights(h, targets.tangential_factor)
    fine = np.linspace(1.5, 6.0, 451)
    k_n, k_t = factor_of(normal, fine), factor_of(tangential, fine)
    residual = np.concatenate(
        [factor_of(normal, h) - targets.normal_factor,
         factor_of(tangential, h) - targets.tangential_factor]
    )  # fmt: skip
    return {
        "normal_weights": [float(v) for v in normal],
        "tangential_weights": [float(v) for v in tangential],
        "basis_first_chords": BASIS_FIRST_CHORDS,
        "basis_spacing_chords": BASIS_SPACING_CHORDS,
        "basis_width_chords": BASIS_WIDTH_CHORDS,
        "fade_start_chords": FADE_START_CHORDS,
        "fade_end_chords": FADE_END_CHORDS,
        "normal_peak_chords": float(fine[np.argmax(k_n)]),
        "normal_peak_factor": float(k_n.max()),
        "tangential_minimum_chords": float(fine[np.argmin(k_t)]),
        "tangential_minimum_factor": float(k_t.min()),
        "rms_residual": float(np.sqrt(np.mean(residual**2))),
        "targets": Path(targets_path).name,
        "targets_source": targets.source,
        "command": command,
    }


def write_fit(fit: dict, out_path: str | Path) -> Path:
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(fit, indent=2) + "\n", encoding="utf-8")
    tmp.replace(out)
    return out
