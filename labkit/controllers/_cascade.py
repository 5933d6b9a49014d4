"""The cascade controller of the lead-screw table: an outer PD/NPD on position feeding the speed
reference of an inner PID/NPID (the loop of the servomechanism paper, its Fig. 10 and Table 3).

Units are the paper's inches: the outer controller's gains in (in/s)/in and its limits
``u_min/u_max`` the speed-reference limits in in/s; the inner controller's gains in V/(in/s)
and its limits in volts. Both loops are sampled at the same ``Ts``. How the loop is stepped
on the plant is :func:`labkit.sim.simulate_cascade`.

A parameter row (what the tuners search) has the columns :data:`COLUMNS` ``[kind]``:

``"PID"``   (outer kp, outer kd, inner kp, inner ki, inner kd)
``"NPID"``  (outer kp, outer kd, outer w1, outer w3,
            inner kp, inner ki, inner kd, inner w1, inner w2, inner w3)

Everything else (N, Ts, e_max, limits, anti-windup) comes from a template :class:`Cascade`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._base import validate as check
from ._pid import NPID, PID, SampledLaw

__all__ = ["Cascade", "COLUMNS", "DEFAULT_BOUNDS", "default_template"]

COLUMNS: dict[str, tuple[str, ...]] = {
    "PID": ("outer_kp", "outer_kd", "inner_kp", "inner_ki", "inner_kd"),
    "NPID": ("outer_kp", "outer_kd", "outer_w1", "outer_w3",
             "inner_kp", "inner_ki", "inner_kd", "inner_w1", "inner_w2", "inner_w3"),
}
"""Cascade kind → the columns of a parameter row, in order."""

DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "outer_kp": (0.5, 20.0), "outer_kd": (0.0, 0.5), "outer_w1": (0.0, 1.5),
    "outer_w3": (0.0, 1.5), "inner_kp": (0.2, 20.0), "inner_ki": (0.0, 40.0),
    "inner_kd": (0.0, 0.05), "inner_w1": (0.0, 1.5), "inner_w2": (0.0, 1.5),
    "inner_w3": (0.0, 1.5),
}
"""Suggested search range of each column (units as in the module notes)."""

_FULL = COLUMNS["NPID"]


@dataclass(frozen=True)
class Cascade:
    """Outer position controller (PD or NPD, ki = 0) feeding the speed reference of an inner one.

    Parameters
    ----------
    outer : PID or NPID
        Position → speed reference, in (in/s)/in; ``ki`` must be 0. Its
        ``u_min/u_max`` limit the speed reference (in/s).
    inner : PID or NPID
        Speed error (in/s) → drive command (V). Both controllers must have the same,
        given, sample time ``Ts``.

    Examples
    --------
    >>> c = Cascade(PID(3.0, 0, 0.05, N=50, Ts=1e-3, u_min=-6, u_max=6),
    ...             PID(2.0, 10.0, 0.0, Ts=1e-3, u_min=-5, u_max=5))
    >>> c.kind, c.Ts
    ('PID', 0.001)
    """

    outer: PID | NPID
    inner: PID | NPID

    def __post_init__(self) -> None:
        for name in ("outer", "inner"):
            c = getattr(self, name)
            if not isinstance(c, PID | NPID):
                raise TypeError(f"Cascade: {name} must be a labkit PID or NPID, got "
                                f"{type(c).__name__}")
            if c.Ts is None:
                raise ValueError(f"Cascade: the {name} controller needs a sample time Ts "
                                 "(both loops run sampled at the same Ts)")
        if self.outer.ki != 0:
            raise ValueError(f"Cascade: the outer (position) controller must have no integral "
                             f"part (ki = 0, a PD or NPD), got ki = {self.outer.ki:g}")
        if abs(self.outer.Ts - self.inner.Ts) > 1e-12 * self.inner.Ts:
            raise ValueError(f"Cascade: outer and inner controllers must share one sample time, "
                             f"got Ts = {self.outer.Ts:g} s and {self.inner.Ts:g} s")

    @property
    def Ts(self) -> float:
        """The common sample time (s)."""
        return float(self.inner.Ts)

    @property
    def kind(self) -> str:
        """``"NPID"`` if either controller is an NPID, else ``"PID"``."""
        return "NPID" if isinstance(self.outer, NPID) or isinstance(self.inner, NPID) else "PID"

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of :meth:`params`, as :data:`COLUMNS` ``[kind]``."""
        return COLUMNS[self.kind]

    def params(self) -> np.ndarray:
        """This cascade's parameter row, columns :attr:`columns`.

        Returns
        -------
        numpy.ndarray, shape (k,)
            The gains (and an NPID cascade's rates) in the order of :attr:`columns`,
            units as in the module notes.
        """
        full = self._full()
        return np.array([full[_FULL.index(c)] for c in self.columns])

    def with_params(self, row) -> Cascade:
        """The same structure with the parameters of ``row`` (columns :attr:`columns`).

        Parameters
        ----------
        row : array_like, shape (k,)
            One parameter row, columns :attr:`columns` (units as in the module notes).

        Returns
        -------
        Cascade
            A new cascade keeping this one's N, Ts, e_max, limits and anti-windup.

        Raises
        ------
        ValueError
            If ``row`` does not have one value per column.
        """
        row = np.asarray(row, dtype=float).ravel()
        if row.size != len(self.columns):
            raise ValueError(f"a {self.kind} cascade row has {len(self.columns)} values "
                             f"({', '.join(self.columns)}), got {row.size}")
        full = dict(zip(_FULL, self._full(), strict=True))
        full.update(zip(self.columns, row.tolist(), strict=True))
        return Cascade(_with(self.outer, full["outer_kp"], 0.0, full["outer_kd"],
                             full["outer_w1"], 0.0, full["outer_w3"]),
                       _with(self.inner, full["inner_kp"], full["inner_ki"], full["inner_kd"],
                             full["inner_w1"], full["inner_w2"], full["inner_w3"]))

    def as_kind(self, kind: str) -> Cascade:
        """This cascade as a "PID" (linear parts) or "NPID" (PIDs become NPIDs with w = 0).

        Parameters
        ----------
        kind : {"PID", "NPID"}
            The wanted kind (case-insensitive).

        Returns
        -------
        Cascade
            ``self`` if it already is of that kind; else a converted copy (an NPID's
            rates are dropped; a PID becomes an NPID with e_max = 1).

        Raises
        ------
        ValueError
            If ``kind`` is neither "PID" nor "NPID".
        """
        kind = _kind(kind)
        if kind == self.kind:
            return self
        conv = _to_npid if kind == "NPID" else _to_pid
        return Cascade(conv(self.outer), conv(self.inner))

    def gain_rows(self) -> dict[str, dict[str, float]]:
        """The two controllers' gains as table rows, for a :class:`pandas.DataFrame`.

        Returns
        -------
        dict
            ``{"outer (position)": {"kp": …, "kd": …[, "w1": …, "w3": …]},
            "inner (speed)": {"kp": …, "ki": …, "kd": …[, "w1": …, "w2": …, "w3": …]}}``,
            the rates only for an NPID cascade; NaN where a controller has no such term.

        Examples
        --------
        >>> c = default_template("PID").with_params([3.0, 0.05, 2.0, 10.0, 0.0])
        >>> c.gain_rows()["inner (speed)"]
        {'kp': 2.0, 'ki': 10.0, 'kd': 0.0}
        """
        full = dict(zip(_FULL, self._full(), strict=True))
        rows = {"outer (position)": {}, "inner (speed)": {}}
        for name in self.columns:
            side, gain = name.split("_")
            rows["outer (position)" if side == "outer" else "inner (speed)"][gain] = full[name]
        return rows

    def laws(self, rows) -> tuple[SampledLaw, SampledLaw]:
        """The outer and inner sampled laws for parameter rows, at rest.

        Parameters
        ----------
        rows : numpy.ndarray, shape (n, k)
            One parameter row per candidate, columns :attr:`columns`.

        Returns
        -------
        (SampledLaw, SampledLaw)
            Outer (position → speed reference) and inner (speed → drive) laws at
            :attr:`Ts`, each over the n candidates; the template's N, e_max, limits and
            anti-windup, the rows' gains and rates.
        """
        rows = np.asarray(rows, dtype=float)
        full = np.zeros((rows.shape[0], len(_FULL)))
        for j, name in enumerate(self.columns):
            full[:, _FULL.index(name)] = rows[:, j]
        okp, okd, ow1, ow3, ikp, iki, ikd, iw1, iw2, iw3 = full.T
        n = (rows.shape[0],)
        outer = _to_npid(self.outer).law(self.Ts, kp=okp, ki=0.0, kd=okd, w1=ow1, w2=0.0,
                                         w3=ow3, shape=n)
        inner = _to_npid(self.inner).law(self.Ts, kp=ikp, ki=iki, kd=ikd, w1=iw1, w2=iw2,
                                         w3=iw3, shape=n)
        return outer, inner

    def _full(self) -> list[float]:
        o, i = _to_npid(self.outer), _to_npid(self.inner)
        return [o.kp, o.kd, o.w1, o.w3, i.kp, i.ki, i.kd, i.w1, i.w2, i.w3]

    def __str__(self) -> str:
        return f"Cascade(outer={self.outer}, inner={self.inner})"


def default_template(kind: str = "PID", *, Ts: float = 1e-3, speed_limit: float = 6.0,
                     u_limit: float = 5.0, e_max_outer: float = 1.0,
                     e_max_inner: float = 1.0) -> Cascade:
    """The template cascade the tuners use by default (gains zero).

    Outer: derivative filtered at N = 50 rad/s, speed reference limited to
    ±``speed_limit`` in/s; inner: N = 200 rad/s, output ±``u_limit`` V,
    clamping anti-windup; both at ``Ts``. For ``kind="NPID"`` the e_max are
    1 inch (outer) and 1 in/s (inner) unless given.

    Parameters
    ----------
    kind : {"PID", "NPID"}
        The kind of both controllers (case-insensitive).
    Ts : float
        Common sample time (s).
    speed_limit : float
        Limit of the outer controller's speed reference (in/s), symmetric.
    u_limit : float
        Limit of the inner controller's drive command (V), symmetric.
    e_max_outer, e_max_inner : float
        Bands of the NPID gains: position error (in) and speed error (in/s);
        unused for ``kind="PID"``.

    Returns
    -------
    Cascade
        A template with all gains (and rates) zero, to fill with :meth:`Cascade.with_params`.

    Raises
    ------
    ValueError
        If ``kind`` is unknown, or ``Ts``, a limit or a band is not a finite number > 0,
        each named.
    """
    for name, value in (("Ts", Ts), ("speed_limit", speed_limit), ("u_limit", u_limit),
                        ("e_max_outer", e_max_outer), ("e_max_inner", e_max_inner)):
        check.positive(name, value, where="default_template")
    outer = PID(0.0, N=50.0, Ts=Ts, u_min=-speed_limit, u_max=speed_limit)
    inner = PID(0.0, N=200.0, Ts=Ts, u_min=-u_limit, u_max=u_limit)
    if _kind(kind) == "NPID":
        outer, inner = _to_npid(outer, e_max_outer), _to_npid(inner, e_max_inner)
    return Cascade(outer, inner)


# ------------------------------------------------------------------- helpers
def _kind(kind: str) -> str:
    k = str(kind).upper()
    if k not in COLUMNS:
        raise ValueError(f"kind must be 'PID' or 'NPID', got {kind!r}")
    return k


def _to_npid(c: PID | NPID, e_max: float = 1.0) -> NPID:
    if isinstance(c, NPID):
        return c
    return NPID(c.kp, c.ki, c.kd, e_max=e_max, N=c.N, Ts=c.Ts, u_min=c.u_min, u_max=c.u_max,
                anti_windup=c.anti_windup)


def _to_pid(c: PID | NPID) -> PID:
    return c.linear() if isinstance(c, NPID) else c


def _with(c: PID | NPID, kp, ki, kd, w1, w2, w3) -> PID | NPID:
    if isinstance(c, NPID):
        return c.with_gains(kp, ki, kd, w1, w2, w3)
    return c.with_gains(kp, ki, kd)
