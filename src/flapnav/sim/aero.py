"""Quasi-steady blade-element wing aerodynamics with ground effect, compiled.

The model (after the Flappy simulator's formulation of the same robot, written anew):
the velocity of a wing section at span r from the hinge, relative to the air, is linear in r,
v(r) = v_hinge − v_wind + r·(ω × ê_span). Its components normal to the wing (U_n) and along the
chord (U_c) give the angle of attack α = atan2(|U_n|, |U_c|), evaluated at the spanwise centre
of pressure r_cp = R·r33/r22. The normal force integrates ½·ρ·c(r)·C_N(α)·|v(r)|² over the span
in closed form through the planform's span moments; it acts against U_n at (r_cp, chordwise
d_cp(α) behind the leading edge, weighted by the z_cp moments). A quadratic rotational damping
moment acts about the span. The motor's Coulomb friction (a smoothed tanh) is added here
too. Ground effect scales the force's component along the normal of the surface below the
wing and the rest (in the surface plane) by fitted factors of the clearance along that normal;
each wing's force carries its fabrication and cycle-to-cycle factor.

`wing_force` is the pure kernel (tested on its own). `AeroCallback` installs it as MuJoCo's
passive-force callback, a numba ``cfunc`` that runs inside ``mj_step`` without the GIL: the
force enters ``qfrc_passive`` through the com-based dof axes (J^T·wrench), every physics step,
from the current state. The callback reads per-plant context arrays through raw addresses
kept in a process-wide registry (MuJoCo callbacks are process-global), matched on the
``mjModel`` pointer, so several plants can live in one process.
"""

from __future__ import annotations

import math
import sys
import threading

import mujoco
import numba
import numpy as np
from numba import carray, cfunc, types
from numba.core import cgutils
from numba.extending import intrinsic

from flapnav.params import RobotParams

# --- float context layout (per plant) ---------------------------------------------------
F_WIND = 0  # 3: air velocity, world frame, m/s
F_CLEARANCE = 3  # 2: clearance the wake feels below each wing, along the surface normal, m
F_RHO = 5
F_LENGTH = 6
F_CHORD = 7
F_R00, F_R11, F_R22, F_R33 = 8, 9, 10, 11
F_ZCP0, F_ZCP1, F_ZCP2, F_ZRD = 12, 13, 14, 15
F_CRD = 16
F_CN = 17  # 3
F_COP = 20  # 4
F_GE_ON = 24
F_GE_NBASIS, F_GE_FIRST, F_GE_SPACING, F_GE_WIDTH = 25, 26, 27, 28
F_FADE_START, F_FADE_END = 29, 30
F_AERO_ON, F_RD_ON = 31, 32
F_FRICTION, F_FRICTION_RATE = 33, 34  # motor Coulomb friction at the hinge, N·m; smoothing rad/s
F_FORCE_SCALE = 35  # 2: each wing's force factor (fabrication × cycle-to-cycle variability)
F_GROUND_NORMAL = 37  # 2 × 3: unit normal of the surface below each wing, world frame
MAX_GE_BASIS = 12
F_GE_NORMAL_W = 43  # MAX_GE_BASIS weights of the factor along the surface normal
F_GE_TANGENT_W = F_GE_NORMAL_W + MAX_GE_BASIS  # ... and of the factor in the surface plane
F_OUT = F_GE_TANGENT_W + MAX_GE_BASIS  # per wing: force(3) point(3) lift drag k_normal k_tangent
F_OUT_STRIDE = 10
F_ACC = F_OUT + 2 * F_OUT_STRIDE  # accumulators: lift_sum, drag_sum(2 wings), steps
F_SCRATCH = F_ACC + 4  # 7 × 3 working vectors of the callback (no allocation per step)
F_ACC_TORQUE = F_SCRATCH + 21  # 3: Σ aerodynamic torque about the torso origin, world, N·m
F_SIZE = F_ACC_TORQUE + 3

# --- int context layout (per plant) -----------------------------------------------------
I_CVEL, I_SUBTREE_COM, I_XPOS, I_XMAT, I_CDOF, I_QFRC = 0, 1, 2, 3, 4, 5
I_FCTX = 6
I_TORSO, I_ROOT = 7, 8
I_WING = 9  # 2 body ids
I_NDOF = 11  # 2 counts
I_NBODY, I_NV = 13, 14
I_QVEL = 15
I_STROKE_DOF = 16  # 2
I_DOFS = 18  # 2 × MAX_DOFS
MAX_DOFS = 8
I_SIZE = I_DOFS + 2 * MAX_DOFS

FRICTION_SMOOTHING_RAD_S = 1.0  # tanh width of the smoothed Coulomb friction (stroke ~300 rad/s)
MAX_PLANTS = 32
_REGISTRY = np.zeros((MAX_PLANTS, 2), dtype=np.int64)  # (mjModel address, int ctx address)
_REGISTRY_ADDRESS = int(_REGISTRY.ctypes.data)
_LOCK = threading.Lock()


@intrinsic
def _as_pointer(typingctx, address):
    """int64 address → void pointer (for carray over memory owned elsewhere)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def _as_address(typingctx, pointer):
    """void pointer → int64 address."""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], cgutils.intp_t)

    return sig, codegen


@numba.njit(cache=True, inline="always")
def _bump(x: float) -> float:
    return math.exp(-0.5 * x * x)


@numba.njit(cache=True)
def ground_effect_factors(clearance_m: float, f: np.ndarray) -> tuple[float, float]:
    """(factor along the surface normal, factor in the surface plane) at ``clearance_m``
    (see GroundEffectParams): 1 + taper·Σ_j a_j·b((h̃ − c_j)/w), exactly 1 beyond the fade."""
    if f[F_GE_ON] == 0.0 or not math.isfinite(clearance_m):
        return 1.0, 1.0
    h = clearance_m / f[F_CHORD]
    start, end = f[F_FADE_START], f[F_FADE_END]
    if h >= end:
        return 1.0, 1.0
    taper = 1.0
    if h > start:
        s = (h - start) / (end - start)
        taper = 1.0 - s * s * (3.0 - 2.0 * s)
    k_normal = 0.0
    k_tangent = 0.0
    for j in range(int(f[F_GE_NBASIS])):
        b = _bump((h - f[F_GE_FIRST] - j * f[F_GE_SPACING]) / f[F_GE_WIDTH])
        k_normal += f[F_GE_NORMAL_W + j] * b
        k_tangent += f[F_GE_TANGENT_W + j] * b
    return 1.0 + taper * k_normal, 1.0 + taper * k_tangent


@numba.njit(cache=True)
def wing_force(
    hinge: np.ndarray,
    e_span: np.ndarray,
    e_normal: np.ndarray,
    e_chord: np.ndarray,
    omega: np.ndarray,
    v_hinge_air: np.ndarray,
    thrust_axis: np.ndarray,
    ground_normal: np.ndarray,
    k_normal: float,
    k_tangent: float,
    scale: float,
    f: np.ndarray,
    out: np.ndarray,
) -> float:
    """Aerodynamic force on one wing; writes force(3), point(3), lift, drag into ``out``.

    All vectors world frame, SI. ``e_chord`` points from the trailing edge to the leading
    edge (the plate hangs along −e_chord from its hinge). ``v_hinge_air`` is the hinge
    point's velocity relative to the air. The plate's force × ``scale`` is split along the
    unit ``ground_normal`` (× ``k_normal``) and in the surface plane (× ``k_tangent``); lift
    is the result along ``thrust_axis``. Returns the rotational-damping moment about
    ``e_span`` in N·m.
    """
    length, chord, rho = f[F_LENGTH], f[F_CHORD], f[F_RHO]
    # ω × ê_span: the rate at which section velocity grows along the span
    gx = omega[1] * e_span[2] - omega[2] * e_span[1]
    gy = omega[2] * e_span[0] - omega[0] * e_span[2]
    gz = omega[0] * e_span[1] - omega[1] * e_span[0]
    n0 = v_hinge_air[0] * e_normal[0] + v_hinge_air[1] * e_normal[1] + v_hinge_air[2] * e_normal[2]
    n1 = gx * e_normal[0] + gy * e_normal[1] + gz * e_normal[2]
    c0 = v_hinge_air[0] * e_chord[0] + v_hinge_air[1] * e_chord[1] + v_hinge_air[2] * e_chord[2]
    c1 = gx * e_chord[0] + gy * e_chord[1] + gz * e_chord[2]
    r_cp = length * f[F_R33] / f[F_R22]
    un = n0 + n1 * r_cp
    uc = c0 + c1 * r_cp
    alpha = math.atan2(abs(un), abs(uc))
    cn = (
        f[F_CN] * math.sin(2.0 * alpha) * math.cos(alpha)
        + f[F_CN + 1] * math.sin(alpha)
        + f[F_CN + 2] * math.cos(2.0 * alpha) * math.sin(alpha)
    )
    a2 = n1 * n1 + c1 * c1
    a1 = 2.0 * (n0 * n1 + c0 * c1)
    a0 = n0 * n0 + c0 * c0
    l2, l3 = length * length, length * length * length
    q = a2 * l3 * f[F_R22] + a1 * l2 * f[F_R11] + a0 * length * f[F_R00]
    qz = a2 * l3 * f[F_ZCP2] + a1 * l2 * f[F_ZCP1] + a0 * length * f[F_ZCP0]
    normal_force = 0.5 * rho * chord * cn * q
    d_cp = (
        f[F_COP]
        + f[F_COP + 1] * math.cos(alpha)
        + f[F_COP + 2] * math.cos(3.0 * alpha)
        + f[F_COP + 3] * math.cos(5.0 * alpha)
    )
    offset = chord * d_cp * qz / q if q > 0.0 else 0.0
    sign = -scale if un > 0.0 else scale
    fx = sign * normal_force * e_normal[0]
    fy = sign * normal_force * e_normal[1]
    fz = sign * normal_force * e_normal[2]
    if k_normal != 1.0 or k_tangent != 1.0:
        along = fx * ground_normal[0] + fy * ground_normal[1] + fz * ground_normal[2]
        nx, ny, nz = along * ground_normal[0], along * ground_normal[1], along * ground_normal[2]
        fx = k_normal * nx + k_tangent * (fx - nx)
        fy = k_normal * ny + k_tangent * (fy - ny)
        fz = k_normal * nz + k_tangent * (fz - nz)
    lift = fx * thrust_axis[0] + fy * thrust_axis[1] + fz * thrust_axis[2]
    px = hinge[0] + r_cp * e_span[0] - offset * e_chord[0]
    py = hinge[1] + r_cp * e_span[1] - offset * e_chord[1]
    pz = hinge[2] + r_cp * e_span[2] - offset * e_chord[2]
    # drag: the force component opposing the motion of the centre of pressure
    rx, ry, rz = px - hinge[0], py - hinge[1], pz - hinge[2]
    vx = v_hinge_air[0] + omega[1] * rz - omega[2] * ry
    vy = v_hinge_air[1] + omega[2] * rx - omega[0] * rz
    vz = v_hinge_air[2] + omega[0] * ry - omega[1] * rx
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    drag = -(fx * vx + fy * vy + fz * vz) / speed if speed > 0.0 else 0.0
    out[0], out[1], out[2] = fx, fy, fz
    out[3], out[4], out[5] = px, py, pz
    out[6] = lift
    out[7] = drag
    pitch_rate = omega[0] * e_span[0] + omega[1] * e_span[1] + omega[2] * e_span[2]
    chord2 = chord * chord
    return (
        -0.125 * rho * f[F_CRD] * length * chord2 * chord2 * f[F_ZRD] * abs(pitch_rate) * pitch_rate
    )


@numba.njit(cache=True)
def _apply(
    ic: np.ndarray,
    f: np.ndarray,
    cvel: np.ndarray,
    subtree_com: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    cdof: np.ndarray,
    qfrc: np.ndarray,
    qvel: np.ndarray,
) -> None:
    """Both wings' aerodynamic wrenches and the motors' Coulomb friction added to ``qfrc``."""
    torso = ic[I_TORSO]
    root = ic[I_ROOT]
    thrust = f[F_SCRATCH : F_SCRATCH + 3]
    hinge = f[F_SCRATCH + 3 : F_SCRATCH + 6]
    e_span = f[F_SCRATCH + 6 : F_SCRATCH + 9]
    e_normal = f[F_SCRATCH + 9 : F_SCRATCH + 12]
    e_chord = f[F_SCRATCH + 12 : F_SCRATCH + 15]
    omega = f[F_SCRATCH + 15 : F_SCRATCH + 18]
    v_air = f[F_SCRATCH + 18 : F_SCRATCH + 21]
    thrust[0] = xmat[torso, 2]
    thrust[1] = xmat[torso, 5]
    thrust[2] = xmat[torso, 8]
    for w in range(2):
        body = ic[I_WING + w]
        side = 1.0 if w == 0 else -1.0
        for k in range(3):
            hinge[k] = xpos[body, k]
            e_normal[k] = xmat[body, 3 * k]
            e_span[k] = side * xmat[body, 3 * k + 1]
            e_chord[k] = xmat[body, 3 * k + 2]
            omega[k] = cvel[body, k]
        cx = hinge[0] - subtree_com[root, 0]
        cy = hinge[1] - subtree_com[root, 1]
        cz = hinge[2] - subtree_com[root, 2]
        v_air[0] = cvel[body, 3] + omega[1] * cz - omega[2] * cy - f[F_WIND]
        v_air[1] = cvel[body, 4] + omega[2] * cx - omega[0] * cz - f[F_WIND + 1]
        v_air[2] = cvel[body, 5] + omega[0] * cy - omega[1] * cx - f[F_WIND + 2]
        k_normal, k_tangent = ground_effect_factors(f[F_CLEARANCE + w], f)
        out = f[F_OUT + w * F_OUT_STRIDE : F_OUT + (w + 1) * F_OUT_STRIDE]
        ground = f[F_GROUND_NORMAL + 3 * w : F_GROUND_NORMAL + 3 * w + 3]
        scale = f[F_FORCE_SCALE + w]
        damping = wing_force(
            hinge, e_span, e_normal, e_chord, omega, v_air, thrust, ground, k_normal, k_tangent,
            scale, f, out,
        )  # fmt: skip
        out[8] = k_normal
        out[9] = k_tangent
        fx, fy, fz = out[0], out[1], out[2]
        if f[F_AERO_ON] == 0.0:
            fx = fy = fz = 0.0
            out[6] = out[7] = 0.0
        if f[F_RD_ON] == 0.0:
            damping = 0.0
        f[F_ACC] += out[6]
        f[F_ACC + 1 + w] += out[7]
        ox = out[3] - xpos[torso, 0]
        oy = out[4] - xpos[torso, 1]
        oz = out[5] - xpos[torso, 2]
        f[F_ACC_TORQUE] += oy * fz - oz * fy + damping * e_span[0]
        f[F_ACC_TORQUE + 1] += oz * fx - ox * fz + damping * e_span[1]
        f[F_ACC_TORQUE + 2] += ox * fy - oy * fx + damping * e_span[2]
        # wrench about the root's subtree com: torque = (p − c) × F + damping·ê_span
        rx = out[3] - subtree_com[root, 0]
        ry = out[4] - subtree_com[root, 1]
        rz = out[5] - subtree_com[root, 2]
        tx = ry * fz - rz * fy + damping * e_span[0]
        ty = rz * fx - rx * fz + damping * e_span[1]
        tz = rx * fy - ry * fx + damping * e_span[2]
        for j in range(ic[I_NDOF + w]):
            dof = ic[I_DOFS + w * MAX_DOFS + j]
            qfrc[dof] += (
                cdof[dof, 0] * tx
                + cdof[dof, 1] * ty
                + cdof[dof, 2] * tz
                + cdof[dof, 3] * fx
                + cdof[dof, 4] * fy
                + cdof[dof, 5] * fz
            )
        # the motor's Coulomb friction, smoothed (a friction-loss constraint costs a solve)
        dof = ic[I_STROKE_DOF + w]
        qfrc[dof] -= f[F_FRICTION] * math.tanh(qvel[dof] / f[F_FRICTION_RATE])
    f[F_ACC + 3] += 1.0


@cfunc(types.void(types.voidptr, types.voidptr), nopython=True)
def _passive(model, data):
    """MuJoCo's passive-force callback: find the plant of ``model`` and add its aero."""
    registry = carray(_as_pointer(_REGISTRY_ADDRESS), (MAX_PLANTS, 2), np.int64)
    address = _as_address(model)
    for slot in range(MAX_PLANTS):
        if registry[slot, 0] == address:
            ic = carray(_as_pointer(registry[slot, 1]), (I_SIZE,), np.int64)
            f = carray(_as_pointer(ic[I_FCTX]), (F_SIZE,), np.float64)
            nbody, nv = ic[I_NBODY], ic[I_NV]
            _apply(
                ic,
                f,
                carray(_as_pointer(ic[I_CVEL]), (nbody, 6), np.float64),
                carray(_as_pointer(ic[I_SUBTREE_COM]), (nbody, 3), np.float64),
                carray(_as_pointer(ic[I_XPOS]), (nbody, 3), np.float64),
                carray(_as_pointer(ic[I_XMAT]), (nbody, 9), np.float64),
                carray(_as_pointer(ic[I_CDOF]), (nv, 6), np.float64),
                carray(_as_pointer(ic[I_QFRC]), (nv,), np.float64),
                carray(_as_pointer(ic[I_QVEL]), (nv,), np.float64),
            )
            return


def pack_params(params: RobotParams) -> np.ndarray:
    """The float context of a plant with its aerodynamic and ground-effect parameters."""
    f = np.zeros(F_SIZE)
    wing, aero, ge, terms = params.wing, params.aero, params.ground_effect, params.terms
    f[F_CLEARANCE : F_CLEARANCE + 2] = np.inf
    f[F_RHO] = aero.air_density_kg_m3
    f[F_LENGTH] = wing.length_m
    f[F_CHORD] = wing.mean_chord_m
    f[F_R00], f[F_R11], f[F_R22], f[F_R33] = wing.r00, wing.r11, wing.r22, wing.r33
    f[F_ZCP0], f[F_ZCP1], f[F_ZCP2], f[F_ZRD] = wing.z_cp0, wing.z_cp1, wing.z_cp2, wing.z_rd
    f[F_CRD] = aero.rotational_damping_coeff
    f[F_CN : F_CN + 3] = aero.normal_coeff
    f[F_COP : F_COP + 4] = aero.cop_coeff
    f[F_GE_ON] = 1.0 if ge.enabled else 0.0
    n_basis = len(ge.normal_weights)
    if n_basis > MAX_GE_BASIS or len(ge.tangential_weights) != n_basis:
        raise ValueError(
            f"ground effect: {n_basis} normal and {len(ge.tangential_weights)} tangential "
            f"weights; both must have the same count, at most {MAX_GE_BASIS}"
        )
    f[F_GE_NBASIS] = n_basis
    f[F_GE_FIRST], f[F_GE_SPACING] = ge.basis_first_chords, ge.basis_spacing_chords
    f[F_GE_WIDTH] = ge.basis_width_chords
    f[F_GE_NORMAL_W : F_GE_NORMAL_W + n_basis] = ge.normal_weights
    f[F_GE_TANGENT_W : F_GE_TANGENT_W + n_basis] = ge.tangential_weights
    f[F_FADE_START], f[F_FADE_END] = ge.fade_start_chords, ge.fade_end_chords
    f[F_FORCE_SCALE : F_FORCE_SCALE + 2] = wing_force_scales(params)
    for w in range(2):
        f[F_GROUND_NORMAL + 3 * w + 2] = 1.0
    f[F_AERO_ON] = 1.0 if terms.aerodynamics else 0.0
    f[F_RD_ON] = 1.0 if terms.rotational_damping and terms.aerodynamics else 0.0
    motor = params.motor
    f[F_FRICTION] = motor.gearbox_efficiency * motor.coulomb_friction_n_m * motor.gear_ratio
    f[F_FRICTION_RATE] = FRICTION_SMOOTHING_RAD_S
    return f


def wing_force_scales(params: RobotParams) -> tuple[float, float]:
    """Each wing's fabrication force factor (left, right): 1 ± ``force_asymmetry``."""
    fab = params.fabrication
    if not (fab.enabled and params.terms.disturbances):
        return 1.0, 1.0
    return 1.0 + fab.force_asymmetry, 1.0 - fab.force_asymmetry


def _ancestor_dofs(model: mujoco.MjModel, body: int) -> list[int]:
    dofs: list[int] = []
    while body > 0:
        start, count = model.body_dofadr[body], model.body_dofnum[body]
        dofs.extend(range(start, start + count))
        body = model.body_parentid[body]
    return sorted(dofs)


class AeroCallback:
    """Wing aerodynamics of one (model, data) pair, computed inside every ``mj_step``.

    Use as a context manager or call ``close()``; while open, ``fctx`` is the live float
    context: write the wind and clearances, read the per-wing outputs and accumulators.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        params: RobotParams,
        torso_body: int,
        wing_bodies: tuple[int, int],
        stroke_dofs: tuple[int, int],
    ) -> None:
        self._model, self._data = model, data
        self.fctx = pack_params(params)
        self.ictx = np.zeros(I_SIZE, dtype=np.int64)
        ic = self.ictx
        ic[I_CVEL] = data.cvel.ctypes.data
        ic[I_SUBTREE_COM] = data.subtree_com.ctypes.data
        ic[I_XPOS] = data.xpos.ctypes.data
        ic[I_XMAT] = data.xmat.ctypes.data
        ic[I_CDOF] = data.cdof.ctypes.data
        ic[I_QFRC] = data.qfrc_passive.ctypes.data
        ic[I_QVEL] = data.qvel.ctypes.data
        ic[I_STROKE_DOF : I_STROKE_DOF + 2] = stroke_dofs
        ic[I_FCTX] = self.fctx.ctypes.data
        ic[I_TORSO] = torso_body
        ic[I_ROOT] = model.body_rootid[wing_bodies[0]]
        for w, body in enumerate(wing_bodies):
            ic[I_WING + w] = body
            dofs = _ancestor_dofs(model, body)
            ic[I_NDOF + w] = len(dofs)
            ic[I_DOFS + w * MAX_DOFS : I_DOFS + w * MAX_DOFS + len(dofs)] = dofs
        ic[I_NBODY] = model.nbody
        ic[I_NV] = model.nv
        with _LOCK:
            free = np.flatnonzero(_REGISTRY[:, 0] == 0)
            if free.size == 0:
                raise RuntimeError(f"more than {MAX_PLANTS} plants alive in one process")
            self._slot = int(free[0])
            _REGISTRY[self._slot, 1] = self.ictx.ctypes.data
            _REGISTRY[self._slot, 0] = model._address
            current = mujoco.get_mjcb_passive()
            if current is None:
                mujoco.set_mjcb_passive(_passive.ctypes)
        self._open = True

    def force_of(self, wing: int) -> np.ndarray:
        """Last step's force(3), point(3), lift, drag, k_normal, k_tangent of wing 0/1."""
        start = F_OUT + wing * F_OUT_STRIDE
        return self.fctx[start : start + F_OUT_STRIDE]

    def reset_accumulators(self) -> None:
        self.fctx[F_ACC : F_ACC + 4] = 0.0
        self.fctx[F_ACC_TORQUE : F_ACC_TORQUE + 3] = 0.0

    def accumulated_torque_n_m(self) -> np.ndarray:
        """Σ aerodynamic torque about the torso origin (world frame) since the last reset."""
        return self.fctx[F_ACC_TORQUE : F_ACC_TORQUE + 3].copy()

    def accumulated(self) -> tuple[float, float, float, int]:
        """(Σ lift N, Σ drag left N, Σ drag right N, steps) since the last reset."""
        a = self.fctx[F_ACC : F_ACC + 4]
        return float(a[0]), float(a[1]), float(a[2]), int(a[3])

    def close(self) -> None:
        if not self._open:
            return
        with _LOCK:
            _REGISTRY[self._slot] = 0
            if not _REGISTRY[:, 0].any():
                mujoco.set_mjcb_passive(None)
        self._open = False

    def __enter__(self) -> AeroCallback:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        if sys.meta_path is not None:  # not during interpreter shutdown
            self.close()
