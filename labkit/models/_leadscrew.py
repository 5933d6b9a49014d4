"""The one-stage lead-screw servomechanism of the NPID / harmony-search paper.

The paper (Shamseldin et al., "Real-time implementation of an enhanced
nonlinear PID controller based on harmony search for one-stage servomechanism
system") describes a DC Motor Electro-Mechanical Module: a 90 V, 1800 rpm DC
motor driving a lead screw whose nut carries a table with a 9-inch stroke, a
±5 V drive input and a 100-pulse-per-revolution optical encoder on the screw
shaft. It gives the four-inertia model (its eqs. 1–4, Table 1) but no
parameter values, so the numbers here are **labkit's own**, chosen so the
stage behaves like that table: about 2000 rpm unloaded at 90 V and 1640 rpm
with its friction (5.5 in/s with a 0.2-inch lead) at full drive, a mechanical
time constant of a few tens of milliseconds (so the paper's 50 ms random input
excites the dynamics), Coulomb friction, a drive
dead zone and a 0.1 mm backlash between nut and table.

Two models of the same machine:

* :meth:`LeadScrewServo.four_inertia_ss` — eqs. 1–4: rotor (θm), screw
  (θb), screw axial motion (Xb) and table (Xt), coupled by the coupling's
  torsional stiffness Kg, the screw bearing's axial stiffness Kbs and the
  nut's axial stiffness Kn, with the armature circuit in front. Linear; its
  resonances lie far above the control bandwidth.
* the reduced (rigid) model used for control design and for the recordings:
  rotor, screw and table as one inertia ``J_eq = Jm + Jb + Mt·r²`` (r the
  screw ratio in m/rad) with viscous and Coulomb/static friction, the drive's
  limit and dead zone, and backlash as a dead band between nut and table.
  :meth:`LeadScrewServo.as_motor` gives it as a :class:`~labkit.models.DCMotor`
  whose input is the drive command (V), so every simulator in labkit runs it.

Units: SI inside (m, rad, s, N, N·m); :meth:`simulate` also reports the table in
inches, the unit of the paper's plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._base import validate as check
from ._dcmotor import DCMotor
from ._sensors import Encoder

if TYPE_CHECKING:  # imported where it is used, as in ._dcmotor
    import control as ct

__all__ = ["LeadScrewServo", "ServoRun", "INCH"]

INCH = 0.0254
"""Metres per inch."""


@dataclass(frozen=True)
class LeadScrewServo:
    """One-stage lead-screw table (see the module docstring for where the numbers come from).

    Parameters
    ----------
    drive_gain : float
        Armature volts per volt of drive command (V/V); 18 maps ±5 V to ±90 V.
    u_max : float
        Drive command limit (V).
    dead_zone : float
        Drive dead zone, in command volts.
    Ra, La, Km : float
        Armature resistance (Ω), inductance (H), torque and back-emf constant (N·m/A).
    Jm, Dm : float
        Rotor inertia (kg·m²) and viscous damping (N·m·s/rad) — eq. 1.
    Jb, Db : float
        Screw-shaft inertia (kg·m²) and viscous damping (N·m·s/rad) — eq. 2.
    lead : float
        Table travel per screw revolution (m); the paper's conversion factor is
        R = lead/(2π) m/rad (:attr:`screw_ratio`).
    Mt, Ct : float
        Table mass (kg) and guide viscous damping (N·s/m) — eq. 4.
    screw_friction, guide_friction : float
        Coulomb friction of screw and bearings (N·m) and of the table guides (N).
    stiction : float
        Static friction as a multiple of Coulomb friction (>= 1).
    backlash : float
        Total nut–table gap (m).
    Kg, Cg : float
        Coupling torsional stiffness (N·m/rad) and damping (N·m·s/rad) — eqs. 1–2.
    Mb, Kbs, Cbs : float
        Screw-shaft mass (kg), axial bearing stiffness (N/m) and damping (N·s/m) — eq. 3.
    Kn, Cn : float
        Nut axial stiffness (N/m) and damping (N·s/m) — eqs. 2–4.
    encoder_counts : int
        Encoder counts per screw revolution (100 pulses, single-edge counting).
    stroke : float
        Usable travel (m): 9 inches.
    """

    drive_gain: float = 18.0
    u_max: float = 5.0
    dead_zone: float = 0.5
    Ra: float = 18.0
    La: float = 0.02
    Km: float = 0.45
    Jm: float = 3.5e-4
    Dm: float = 1.0e-4
    Jb: float = 1.0e-4
    Db: float = 1.0e-4
    lead: float = 0.2 * INCH
    Mt: float = 3.0
    Ct: float = 20.0
    screw_friction: float = 0.04
    guide_friction: float = 15.0
    stiction: float = 1.3
    backlash: float = 1.0e-4
    Kg: float = 150.0
    Cg: float = 0.01
    Mb: float = 1.0
    Kbs: float = 2.0e8
    Cbs: float = 2.0e3
    Kn: float = 1.0e8
    Cn: float = 1.0e3
    encoder_counts: int = 100
    stroke: float = 9 * INCH

    def __post_init__(self) -> None:
        where = "LeadScrewServo"
        for name in ("drive_gain", "u_max", "Ra", "La", "Km", "Jm", "Jb", "lead", "Mt", "Kg",
                     "Mb", "Kbs", "Kn", "stroke"):
            check.positive(name, getattr(self, name), where=where)
        for name in ("dead_zone", "Dm", "Db", "Ct", "screw_friction", "guide_friction",
                     "backlash", "Cg", "Cbs", "Cn"):
            check.nonnegative(name, getattr(self, name), where=where)
        if self.stiction < 1:
            raise ValueError(f"{where}: stiction must be >= 1 (static >= Coulomb friction), "
                             f"got {self.stiction}")
        check.count("encoder_counts", self.encoder_counts, 1, where=where)

    # ------------------------------------------------------------- derived
    @property
    def screw_ratio(self) -> float:
        """The paper's conversion factor R: table metres per screw radian (m/rad)."""
        return self.lead / (2 * math.pi)

    @property
    def J_eq(self) -> float:
        """Rigid-body inertia at the screw: Jm + Jb + Mt·R² (kg·m²)."""
        return self.Jm + self.Jb + self.Mt * self.screw_ratio ** 2

    @property
    def D_eq(self) -> float:
        """Rigid-body viscous damping at the screw: Dm + Db + Ct·R² (N·m·s/rad)."""
        return self.Dm + self.Db + self.Ct * self.screw_ratio ** 2

    @property
    def coulomb_eq(self) -> float:
        """Coulomb friction at the screw: screw friction + guide friction·R (N·m)."""
        return self.screw_friction + self.guide_friction * self.screw_ratio

    def as_motor(self) -> DCMotor:
        """The reduced model as a DC motor driven by the drive command (V → rad/s of the screw).

        The armature equation ``La di/dt = G·u − Ra i − Km ω`` is divided by the
        drive gain G, so the motor's input is the command u itself; its voltage
        limit and dead zone are the drive's.

        Returns
        -------
        DCMotor
            R = Ra/G, L = La/G, J = :attr:`J_eq`, b = :attr:`D_eq`, K = Km, Kb = Km/G,
            ``v_max = u_max``, Coulomb friction :attr:`coulomb_eq` and static friction
            ``stiction`` × :attr:`coulomb_eq`; its speed is the screw's (rad/s).
        """
        g = self.drive_gain
        return DCMotor(R=self.Ra / g, L=self.La / g, J=self.J_eq, b=self.D_eq, K=self.Km,
                       Kb=self.Km / g, v_max=self.u_max, coulomb=self.coulomb_eq,
                       static=self.stiction * self.coulomb_eq, dead_zone=self.dead_zone,
                       name="leadscrew (rigid)",
                       source="labkit.models.LeadScrewServo reduced model")

    def speed_tf(self) -> ct.TransferFunction:
        """Reduced linear model: drive command (V) → table speed (m/s).

        Returns
        -------
        control.TransferFunction
            The linear :meth:`as_motor` speed transfer function times :attr:`screw_ratio`;
            input ``"u"``, output ``"table speed"``. Friction, limit, dead zone and backlash
            are left out.
        """
        import control as ct

        g = self.as_motor().linear().speed_tf()
        return ct.tf(g.num[0][0] * self.screw_ratio, g.den[0][0], inputs="u",
                     outputs="table speed")

    def position_tf(self) -> ct.TransferFunction:
        """Reduced linear model: drive command (V) → table position (m).

        Returns
        -------
        control.TransferFunction
            :meth:`speed_tf` times 1/s; input ``"u"``, output ``"table position"``.
        """
        import control as ct

        g = self.speed_tf()
        return ct.tf(g.num[0][0], np.polymul(g.den[0][0], [1.0, 0.0]), inputs="u",
                     outputs="table position")

    def four_inertia_ss(self) -> ct.StateSpace:
        """Eqs. 1–4 with the armature circuit: drive command (V) → (θm, θb, Xb, Xt).

        States: i (A), θm, ωm (rad, rad/s), θb, ωb, Xb, vb (m, m/s), Xt, vt. The
        motor torque is Tm = Km·i and the armature obeys La di/dt = G·u − Ra i − Km ωm.
        Backlash and Coulomb friction are left out (the model is linear).

        Returns
        -------
        control.StateSpace
            The nine states above, input ``u`` (V), outputs ``theta_m``, ``theta_b`` (rad),
            ``X_b`` and ``X_t`` (m).
        """
        import control as ct

        r = self.screw_ratio
        A = np.zeros((9, 9))
        B = np.zeros((9, 1))
        i, th_m, w_m, th_b, w_b, x_b, v_b, x_t, v_t = range(9)
        A[i, i], A[i, w_m] = -self.Ra / self.La, -self.Km / self.La
        B[i, 0] = self.drive_gain / self.La
        # eq. 1: Jm θm'' + Dm θm' + Cg(θm' − θb') + Kg(θm − θb) = Km i
        A[th_m, w_m] = 1.0
        A[w_m, i] = self.Km / self.Jm
        A[w_m, [w_m, w_b]] = np.array([-(self.Dm + self.Cg), self.Cg]) / self.Jm
        A[w_m, [th_m, th_b]] = np.array([-self.Kg, self.Kg]) / self.Jm
        # nut force F = Cn(R θb' + Xb' − Xt') + Kn(R θb + Xb − Xt)
        nut_pos = np.zeros(9)
        nut_pos[[th_b, x_b, x_t]] = self.Kn * np.array([r, 1.0, -1.0])
        nut_pos[[w_b, v_b, v_t]] = self.Cn * np.array([r, 1.0, -1.0])
        # eq. 2: Jb θb'' + Db θb' + R·F = Cg(θm' − θb') + Kg(θm − θb)
        A[th_b, w_b] = 1.0
        row = -r * nut_pos
        row[[w_m, w_b]] += np.array([self.Cg, -(self.Cg + self.Db)])
        row[[th_m, th_b]] += np.array([self.Kg, -self.Kg])
        A[w_b] = row / self.Jb
        # eq. 3: Mb Xb'' + Cbs Xb' + Kbs Xb + F = 0
        A[x_b, v_b] = 1.0
        row = -nut_pos.copy()
        row[v_b] -= self.Cbs
        row[x_b] -= self.Kbs
        A[v_b] = row / self.Mb
        # eq. 4: Mt Xt'' + Ct Xt' = F
        A[x_t, v_t] = 1.0
        row = nut_pos.copy()
        row[v_t] -= self.Ct
        A[v_t] = row / self.Mt
        C = np.zeros((4, 9))
        C[0, th_m], C[1, th_b], C[2, x_b], C[3, x_t] = 1.0, 1.0, 1.0, 1.0
        return ct.ss(A, B, C, np.zeros((4, 1)), inputs="u",
                     outputs=["theta_m", "theta_b", "X_b", "X_t"],
                     states=["i", "theta_m", "omega_m", "theta_b", "omega_b", "X_b", "v_b",
                             "X_t", "v_t"], name="four-inertia lead screw")

    # ---------------------------------------------------------- simulation
    def simulate(self, t, u, *, substeps: int = 1) -> ServoRun:
        """Reduced nonlinear model under a drive command ``u`` (V) held between samples.

        Friction, the drive's limit and dead zone come from :meth:`as_motor`;
        the table follows the nut through the backlash dead band. Returns the
        screw angle and speed, the nut and table positions, and the encoder
        count (what a rig measures).

        Parameters
        ----------
        t : array_like, shape (n,)
            Uniformly spaced sample times (s).
        u : float or array_like, shape (n,)
            Drive command (V), held constant from ``t[k]`` to ``t[k+1]``.
        substeps : int
            Integration steps per sample (see :meth:`DCMotor.simulate`).

        Returns
        -------
        ServoRun
            Command, applied command, current, screw speed and angle, nut and table
            positions (m) and encoder counts, one value per sample.
        """
        run = self.as_motor().simulate(t, u, substeps=substeps)
        nut = self.screw_ratio * run.theta
        table = _backlash(nut, self.backlash)
        return ServoRun(t=run.t, u=run.v, u_applied=run.v_applied, i=run.i,
                        omega=run.omega, theta=run.theta, nut=nut, table=table,
                        counts=self.encoder.counts(run.theta))

    @property
    def encoder(self) -> Encoder:
        """The screw-shaft encoder."""
        return Encoder(self.encoder_counts)


@dataclass(frozen=True)
class ServoRun:
    """Result of :meth:`LeadScrewServo.simulate` (SI units; counts as integers).

    Attributes
    ----------
    t : numpy.ndarray
        Sample times (s).
    u : numpy.ndarray
        Drive command (V).
    u_applied : numpy.ndarray
        Command reaching the motor (V), after the drive's limit and dead zone.
    i : numpy.ndarray
        Motor current (A).
    omega : numpy.ndarray
        Screw speed (rad/s).
    theta : numpy.ndarray
        Screw angle (rad).
    nut : numpy.ndarray
        Nut position (m).
    table : numpy.ndarray
        Table position (m), the nut's through the backlash (:attr:`table_inches` in inches).
    counts : numpy.ndarray
        Encoder counts (integers), what a rig measures.
    """

    t: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    i: np.ndarray
    omega: np.ndarray
    theta: np.ndarray
    nut: np.ndarray
    table: np.ndarray
    counts: np.ndarray

    @property
    def table_inches(self) -> np.ndarray:
        """Table position in inches."""
        return self.table / INCH


def _backlash(drive: np.ndarray, gap: float) -> np.ndarray:
    """Output of a backlash (dead band) of total width ``gap`` driven by ``drive``.

    The follower stays put while the driver moves inside the gap and is pushed
    along once the driver reaches either side. Starts centred.
    """
    if gap == 0:
        return drive.copy()
    half = gap / 2
    out = np.empty_like(drive)
    y = drive[0]
    for k, x in enumerate(drive):
        y = min(max(y, x - half), x + half)
        out[k] = y
    return out
