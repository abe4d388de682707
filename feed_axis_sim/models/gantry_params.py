"""Parameters of the three-axis gantry of seed paper 002 (DX1200) and of its feed drives.

The structure (Table 1 masses, inertias and lever arms; the linear guides of the three joints;
the axial stiffness of the screws; the joint damping of eq. 5) is :class:`GantryParams`, the
``plant.*`` section of config/gantry.yaml; the three rigid-screw-equivalent servo drives are
:class:`GantryDrives` (``drives.*`` less the controllers' gains, which
:mod:`feed_axis_sim.sim.gantry_config` adds). All frozen dataclasses in SI units; the equations that use them are in
:mod:`feed_axis_sim.models.gantry_dynamics` and :mod:`feed_axis_sim.models.gantry_plant`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from feed_axis_sim.models.hertz_contact import GuideParams
from feed_axis_sim.params import build, spec

__all__ = [
    "BodyParams", "GeometryParams", "GuidesParams", "DriveStiffnessParams", "DampingParams",
    "GantryParams", "AxisDriveParams", "GantryDrives",
]


@dataclass(frozen=True, kw_only=True)
class BodyParams:
    """Masses and inertias, Table 1, in machine axes (X along the beam, Y beam travel, Z up).

    Table 1 lists J1, J2, J3 in the CAD frame of its Fig. 1 whose second axis is vertical
    and third along the beam (the headstock's smallest inertia, 14 kg m², must be about its
    long vertical axis; the beam's, 92 kg m², about its long X axis). Machine axes:
    (Jx, Jy, Jz) = (Table J_z, J_x, J_y). See docs/gantry.md.
    """

    m1: float = spec(1454.0, unit="kg", positive=True, doc="beam mass, Table 1")
    m2: float = spec(240.0, unit="kg", positive=True, doc="ram mass, Table 1")
    m3: float = spec(638.0, unit="kg", positive=True, doc="headstock-spindle mass, Table 1")
    m4: float = spec(8.0, unit="kg", min=0.0, doc="tool mass, Table 1 (inertia neglected)")
    J1x: float = spec(92.0, unit="kg m^2", min=0.0, doc="beam about X (Table 1 J1z)")
    J1y: float = spec(969.0, unit="kg m^2", min=0.0, doc="beam about Y (Table 1 J1x)")
    J1z: float = spec(923.0, unit="kg m^2", min=0.0, doc="beam about Z (Table 1 J1y)")
    J2x: float = spec(12.0, unit="kg m^2", min=0.0, doc="ram about X (Table 1 J2z)")
    J2y: float = spec(19.0, unit="kg m^2", min=0.0, doc="ram about Y (Table 1 J2x)")
    J2z: float = spec(8.0, unit="kg m^2", min=0.0, doc="ram about Z (Table 1 J2y)")
    J3x: float = spec(206.0, unit="kg m^2", min=0.0, doc="headstock about X (Table 1 J3z)")
    J3y: float = spec(210.0, unit="kg m^2", min=0.0, doc="headstock about Y (Table 1 J3x)")
    J3z: float = spec(14.0, unit="kg m^2", min=0.0, doc="headstock about Z (Table 1 J3y)")


@dataclass(frozen=True, kw_only=True)
class GeometryParams:
    """Lever arms [m]. L, b2, c1, c2, h3, h4 from Table 1; the rest estimated or identified."""

    L: float = spec(2.320, unit="m", positive=True, doc="beam carriage span along X (Table 1 L), eq. (9)")
    b2: float = spec(0.420, unit="m", positive=True, doc="beam carriage spacing along Y (Table 1 b2), eq. (8)")
    c1: float = spec(0.172, unit="m", doc="Y offset beam carriage centre -> ram guides (Table 1 c1)")
    c2: float = spec(0.283, unit="m", doc="Y offset ram guides -> headstock CG (Table 1 c2)")
    h3: float = spec(0.420, unit="m", doc="ram guide centre -> headstock CG at z3g = 0, downward (Table 1 h3)")
    h4: float = spec(0.630, unit="m", doc="headstock CG -> tool, downward (Table 1 h4)")
    H1: float = spec(0.38, unit="m", doc="beam CG above the bed carriage plane (half the beam height)")
    H2: float = spec(0.38, unit="m", doc="ram guide centre above the bed carriage plane")
    z3c: float = spec(0.275, unit="m", doc="z3g at which the headstock CG passes its carriage centre")
    zY: float = spec(0.0, unit="m", doc="height of the Y screws above the bed carriage plane")
    a2: float = spec(0.40, unit="m", positive=True, doc="ram rail spacing (Z) on the beam face, identified")
    s2: float = spec(0.40, unit="m", positive=True, doc="ram carriage spacing (X), identified")
    a3: float = spec(0.30, unit="m", positive=True, doc="headstock rail spacing (X), identified")
    s3: float = spec(0.50, unit="m", positive=True, doc="headstock carriage spacing (Z), identified")


def _hg35() -> GuideParams:
    # HIWIN HG35 (HGH35CA), preload ZA: C, C0 catalogue; ball diameter, z estimates
    return GuideParams(C=49.52e3, C0=69.16e3, preload_ratio=0.05, D_w=6.35e-3, z=11)


@dataclass(frozen=True, kw_only=True)
class GuidesParams:
    """The linear guides of the three joints (Hertz contact, eqs. 6-7)."""

    joint1: GuideParams = spec(GuideParams(), doc="beam on bed: 4 carriages HIWIN HG45CA ZA")
    joint2: GuideParams = spec(_hg35(), doc="ram on beam: 4 carriages HIWIN HG35CA ZA")
    joint3: GuideParams = spec(_hg35(), doc="headstock on ram: 4 carriages HIWIN HG35CA ZA")


@dataclass(frozen=True, kw_only=True)
class DriveStiffnessParams:
    """Axial stiffness of screw + nut + bearings of each feed drive (identified, Table 2)."""

    k_y: float = spec(1.5e8, unit="N/m", positive=True, doc="per gantry side (two Y screws at x = ±L/2)")
    k_x: float = spec(2.0e8, unit="N/m", positive=True, doc="X screw (ram)")
    k_z: float = spec(2.0e8, unit="N/m", positive=True, doc="Z screw (headstock)")


@dataclass(frozen=True, kw_only=True)
class DampingParams:
    """Viscous joint damping, eq. (5): c_i = (2ζ / 2πf_ref) K_ii.

    The paper's machine is lightly damped: after acceleration and braking "a period of
    vibration ... will continue for some seconds" (Sections 5.1, 5.2), i.e. modal damping of
    0.002-0.005 for the first modes (a 50 Hz mode decaying to 5 % in 2-4 s). ζ = 0.003 at
    f_ref = 50 Hz gives 0.0027-0.0039 for the three lowest modes
    (:func:`feed_axis_sim.analysis.gantry_modal.modal_damping`).
    """

    zeta: float = spec(0.003, min=0.0, max=1.0, runtime=True,
                       doc="damping ratio at f_ref (the paper's 'some seconds' of ringing: 0.002-0.005)")
    f_ref: float = spec(50.0, unit="Hz", positive=True, doc="reference frequency (first mode)")


@dataclass(frozen=True, kw_only=True)
class GantryParams:
    """The gantry structure (plant.* in config/gantry.yaml)."""

    bodies: BodyParams = spec(BodyParams())
    geometry: GeometryParams = spec(GeometryParams())
    guides: GuidesParams = spec(GuidesParams())
    drive_stiffness: DriveStiffnessParams = spec(DriveStiffnessParams())
    damping: DampingParams = spec(DampingParams())
    gravity: bool = spec(False, doc="weight in the equations of motion (the paper's appendix has none); "
                                    "the guide loads always include it")
    x_initial: float = spec(0.0, unit="m", doc="x2g at t = 0")
    y_initial: float = spec(0.0, unit="m", doc="y1g at t = 0")
    z_initial: float = spec(0.0, unit="m", doc="z3g at t = 0")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], prefix: str = "plant.") -> GantryParams:
        """The structure from the nested parameter mapping under ``prefix``, validated."""
        out: GantryParams = build(cls, mapping, prefix)
        return out


@dataclass(frozen=True, kw_only=True)
class AxisDriveParams:
    """Rigid-screw-equivalent servo drive of one axis (its controller's gains are the
    machine's: :class:`feed_axis_sim.sim.gantry_config.GantryAxisDrive`)."""

    R: float = spec(unit="ohm", positive=True, doc="armature resistance")
    L: float = spec(unit="H", positive=True, doc="armature inductance")
    k_T: float = spec(unit="N m/A", positive=True, doc="torque constant")
    k_e: float = spec(unit="V s/rad", positive=True, doc="back-EMF constant")
    J_motor: float = spec(unit="kg m^2", positive=True, doc="rotor inertia")
    J_screw: float = spec(unit="kg m^2", min=0.0, doc="screw + coupling inertia")
    p: float = spec(unit="m", positive=True, doc="screw lead")
    c_v: float = spec(0.0, unit="N s/m", min=0.0, doc="viscous friction on the axis")
    i_max: float = spec(unit="A", positive=True, doc="drive current limit (controller window)")

    @property
    def h(self) -> float:
        """Screw ratio p / 2π [m/rad]."""
        return self.p / (2.0 * math.pi)

    @property
    def m_reflected(self) -> float:
        """(J_motor + J_screw) / h² [kg]: the drive's inertia seen on the axis."""
        return (self.J_motor + self.J_screw) / self.h**2


@dataclass(frozen=True, kw_only=True)
class GantryDrives:
    """The drives of X, Y and Z (drives.x / drives.y / drives.z in config/gantry.yaml)."""

    x: AxisDriveParams = spec()
    y: AxisDriveParams = spec()
    z: AxisDriveParams = spec()

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], prefix: str = "drives.") -> GantryDrives:
        """The three drives from the nested parameter mapping under ``prefix``, validated."""
        out: GantryDrives = build(cls, mapping, prefix)
        return out

    def axis(self, j: int) -> AxisDriveParams:
        """The drive of axis j (0 X, 1 Y, 2 Z)."""
        return (self.x, self.y, self.z)[j]
