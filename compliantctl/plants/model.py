"""The immutable lumped-parameter model every drive builder returns.

Second-order form (seed, eq. 2.7 / 2.36):

.. math::

    J \\ddot q + B \\dot q + K q = G u + G_d d

with ``q`` the named coordinates (motor and load angles, reflected to the joint), ``u`` the
commands (motor torques or voltages, through the command map, e.g. G_dec of the waist) and
``d`` the load disturbance torques. ``ss()`` gives the first-order ``control.StateSpace``
with states ``[q, q_dot]`` (plus winding currents with inductance) and named outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import ParameterError, SignalNameError
from ..parts.drive import Drive
from ..parts.stiffness import StiffnessCurve
from .._readonly import readonly
from .._summary import name_list, summary_lines
from .changes import replaced

__all__ = ["Spring", "SecondOrderForm", "CompliantModel", "ELECTRICAL_MODELS", "Signal"]

#: Electrical models of the actuators (seed 2.3, 2.4 and the current dynamics).
ELECTRICAL_MODELS = ("torque", "voltage", "voltage_inductance")


@dataclass(frozen=True, kw_only=True)
class Spring:
    """A compliant element whose deflection is a linear function of the coordinates.

    Parameters
    ----------
    name : str
        Element name (``"gear"``, ``"cable1"``...); outputs ``delta_<name>`` and
        ``tau_<name>`` (``force_<name>`` for a linear spring) are offered.
    coefficients : array, shape (n,)
        δ = c · q, deflection in rad (torsional) or m (linear).
    stiffness : float
        Tangent stiffness [N m/rad] or [N/m].
    damping : float
        Damping in parallel [N m s/rad] or [N s/m], including the Rayleigh share α k.
    linear : bool
        True for a cable (deflection in m, force in N).
    curve : StiffnessCurve or None
        Nonlinear torque–deflection curve (harmonic drive) for verification.
    backlash : float
        Total backlash of the element [rad] for verification (0 = none).
    operating_torque : float or None
        Torque the element transmits at the operating point [N m], where ``stiffness`` is the
        tangent of the curve (None: not stated by the plant).
    """

    name: str
    coefficients: np.ndarray
    stiffness: float
    damping: float = 0.0
    linear: bool = False
    curve: StiffnessCurve | None = None
    backlash: float = 0.0
    operating_torque: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficients", readonly(self.coefficients))

    @property
    def output_name(self) -> str:
        """Name of the transmitted torque (force) output."""
        return ("force_" if self.linear else "tau_") + self.name


@dataclass(frozen=True)
class Signal:
    """An available output: ``y = C x + D u`` row, with its unit."""

    name: str
    c: np.ndarray
    d: np.ndarray
    unit: str


@dataclass(frozen=True, kw_only=True)
class SecondOrderForm:
    """Named second-order form J q'' + B q' + K q = G u + Gd d (SI units).

    With ``electrical="voltage_inductance"`` the inputs ``u`` of this form are the winding
    currents (``inputs`` says so); the current dynamics are in the state-space model.
    """

    J: np.ndarray
    B: np.ndarray
    K: np.ndarray
    G: np.ndarray
    Gd: np.ndarray
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    disturbances: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class CompliantModel:
    """Immutable linear model of a compliant drive (or of a set of coupled drives).

    Build it with a builder of :mod:`compliantctl.plants`; do not mutate it (arrays are
    read-only). ``rebuilt(**changes)`` gives the model for changed parameters.

    There is no untyped bag of extra facts: what a builder knows beyond the matrices is in
    ``params`` (the waist's ``params.decoupling_gain`` and ``params.coupling``), and a model
    with more structure is a subclass with typed fields
    (:class:`compliantctl.legs.model.LegsModel`: operating point, independent joints, holding
    commands). Code that needs such a model checks its type, never a builder's name.

    Parameters
    ----------
    name : str
        Model name (the plant's).
    coordinates : tuple of str
        Names of the generalised coordinates q (angles [rad] reflected to the joint).
    inertia, damping, stiffness : array, shape (n, n)
        J, mechanical B (without back-EMF) and K.
    springs : tuple of Spring
        The compliant elements (their deflections and torques are outputs).
    drives : tuple of Drive
        Actuators (reflected), one per entry of ``drive_coordinates``.
    drive_coordinates : tuple of int
        Coordinate index each drive acts on.
    command_names : tuple of str
        Names of the model's command inputs.
    command_map : array, shape (n_drives, n_commands)
        Drive command = command_map @ u (identity, or G_dec for the waist).
    disturbance_names : tuple of str
        Names of the load disturbance torques.
    disturbance_matrix : array, shape (n, n_disturbances)
        G_d.
    electrical : {"torque", "voltage", "voltage_inductance"}
        Actuator model: current-controlled torque input (2.3), voltage with L_m ≈ 0 (2.4),
        voltage with winding current states.
    params : object
        The frozen parameter object the builder received.
    builder : callable
        The builder (params -> model), for :meth:`rebuilt`.
    extra_signals : tuple of Signal
        Further outputs (e.g. frame positions, centre of mass of a legs model) whose ``c``
        rows act on the mechanical states ``[q, q_dot]`` (length 2n) and ``d`` rows on the
        inputs; they are padded to the full state (currents) in :meth:`signals`.
    """

    name: str
    coordinates: tuple[str, ...]
    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    springs: tuple[Spring, ...]
    drives: tuple[Drive, ...]
    drive_coordinates: tuple[int, ...]
    command_names: tuple[str, ...]
    command_map: np.ndarray
    disturbance_names: tuple[str, ...]
    disturbance_matrix: np.ndarray
    electrical: str = "torque"
    params: Any = None
    builder: Callable[[Any], "CompliantModel"] | None = field(default=None, compare=False)
    extra_signals: tuple[Signal, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.coordinates)
        for attr in ("inertia", "damping", "stiffness"):
            arr = readonly(getattr(self, attr))
            if arr.shape != (n, n):
                raise ParameterError(f"model {self.name!r}: {attr} has shape {arr.shape}, expected ({n}, {n})")
            object.__setattr__(self, attr, arr)
        object.__setattr__(self, "command_map", readonly(np.atleast_2d(self.command_map)))
        object.__setattr__(self, "disturbance_matrix", readonly(self.disturbance_matrix).reshape(n, -1))
        if self.electrical not in ELECTRICAL_MODELS:
            raise ParameterError(f"model {self.name!r}: electrical must be one of {ELECTRICAL_MODELS}, "
                                 f"got {self.electrical!r}")
        if self.command_map.shape != (len(self.drives), len(self.command_names)):
            raise ParameterError(f"model {self.name!r}: command_map has shape {self.command_map.shape}, "
                                 f"expected ({len(self.drives)}, {len(self.command_names)})")
        if self.electrical == "voltage_inductance":
            for d in self.drives:
                if d.inductance <= 0:
                    raise ParameterError(f"model {self.name!r}: drive {d.name!r} has inductance "
                                         f"{d.inductance} H; voltage_inductance needs L_m > 0 H")
        if np.any(np.diag(self.inertia) <= 0):
            raise ParameterError(f"model {self.name!r}: every inertia must be > 0 kg*m^2, got diag(J) = "
                                 f"{np.diag(self.inertia)}")

    def __repr__(self) -> str:
        return summary_lines(self._repr_title(), self._repr_rows())

    def _repr_title(self) -> str:
        """First line of the repr: type, name, sizes, electrical model."""
        return (f"{type(self).__name__} {self.name!r} ({self.electrical}): {self.n_coordinates} coordinates, "
                f"{len(self.state_names)} states, {len(self.command_names)} commands, "
                f"{len(self.disturbance_names)} disturbances")

    def _repr_rows(self) -> list[tuple[str, str]]:
        """Rows of the repr: names truncated, the drives' catalog parts and ratios."""
        def drive_text(d: Drive) -> str:
            parts = [f"{d.motor.name}/{d.winding}" if d.motor else "", d.gearbox.name if d.gearbox else ""]
            return f"{d.name} ({', '.join(p for p in parts if p) or 'no catalog parts'}; N = {d.ratio:g})"
        return [("coordinates", name_list(self.coordinates)),
                ("drives", name_list([drive_text(d) for d in self.drives])),
                ("springs", name_list([sp.name for sp in self.springs])),
                ("commands", name_list(self.command_names)),
                ("disturbances", name_list(self.disturbance_names)),
                ("outputs", name_list(self.output_names)),
                ("parameters", type(self.params).__name__ if self.params is not None else "-")]

    # ------------------------------------------------------------------ names
    @property
    def n_coordinates(self) -> int:
        """Number n of generalised coordinates q."""
        return len(self.coordinates)

    @property
    def velocity_names(self) -> tuple[str, ...]:
        """Names of the velocities q' [rad/s]: ``<coordinate>_dot``."""
        return tuple(f"{q}_dot" for q in self.coordinates)

    @property
    def current_names(self) -> tuple[str, ...]:
        """Names of the winding currents [A]: ``i_<drive>``, one per drive."""
        return tuple(f"i_{d.name}" for d in self.drives)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states of :meth:`ss`: ``[q, q_dot]``, plus the currents with ``voltage_inductance``."""
        extra = self.current_names if self.electrical == "voltage_inductance" else ()
        return self.coordinates + self.velocity_names + extra

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs of :meth:`ss`: the commands, then the disturbance torques."""
        return self.command_names + self.disturbance_names

    @property
    def dt(self) -> float:
        """Sample time [s]: 0 (continuous), as python-control."""
        return 0.0

    # ------------------------------------------------------------------ matrices
    def _selector(self) -> np.ndarray:
        e = np.zeros((self.n_coordinates, len(self.drives)))
        for j, i in enumerate(self.drive_coordinates):
            e[i, j] = 1.0
        return e

    def second_order(self) -> SecondOrderForm:
        """The named second-order form (J, B, K, G, Gd) for this electrical model.

        - ``torque``: G = E M (E selects the motor coordinates, M the command map).
        - ``voltage``: G = E diag(N K_t / R_m) M and B gains E diag(N² K_t K_b / R_m) Eᵀ (2.4).
        - ``voltage_inductance``: inputs are the winding currents, G = E diag(N K_t).

        Returns
        -------
        SecondOrderForm
            J [kg m^2], B [N m s/rad], K [N m/rad], G (per N m, V or A of the inputs) and Gd
            (per N m of the disturbances), with the coordinate, input and disturbance names;
            read-only arrays.
        """
        e = self._selector()
        b = np.array(self.damping)
        if self.electrical == "torque":
            g, inputs = e @ self.command_map, self.command_names
        elif self.electrical == "voltage":
            g = e @ np.diag([d.voltage_gain for d in self.drives]) @ self.command_map
            b = b + e @ np.diag([d.back_emf_damping for d in self.drives]) @ e.T
            inputs = self.command_names
        else:
            g, inputs = e @ np.diag([d.torque_constant for d in self.drives]), self.current_names
        return SecondOrderForm(J=readonly(self.inertia), B=readonly(b), K=readonly(self.stiffness), G=readonly(g),
                               Gd=readonly(self.disturbance_matrix), coordinates=self.coordinates,
                               inputs=tuple(inputs), disturbances=self.disturbance_names)

    def abcd_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the first-order model over all inputs (commands then disturbances).

        Returns
        -------
        A : ndarray, shape (nx, nx)
            State matrix over :attr:`state_names` (x = [q, q_dot(, i)]), SI units.
        B : ndarray, shape (nx, nu)
            Input matrix over :attr:`input_names`, SI units.

        Computed once per model (models are immutable); each call returns new copies.
        """
        known = self.__dict__.get("_abcd")
        if known is None:
            known = tuple(readonly(m, copy=False) for m in self._computed_abcd())
            object.__setattr__(self, "_abcd", known)  # not a field: eq, repr and replace ignore it
        return known[0].copy(), known[1].copy()

    def _computed_abcd(self) -> tuple[np.ndarray, np.ndarray]:
        n, nd = self.n_coordinates, len(self.drives)
        so = self.second_order()
        jinv = np.linalg.inv(self.inertia)
        nc, nw = len(self.command_names), len(self.disturbance_names)
        if self.electrical != "voltage_inductance":
            a = np.block([[np.zeros((n, n)), np.eye(n)], [-jinv @ so.K, -jinv @ so.B]])
            bu = np.vstack([np.zeros((n, nc)), jinv @ so.G])
            bd = np.vstack([np.zeros((n, nw)), jinv @ so.Gd])
            return a, np.hstack([bu, bd])
        e = self._selector()
        inv_l = np.diag([1.0 / d.inductance for d in self.drives])
        a = np.block([
            [np.zeros((n, n)), np.eye(n), np.zeros((n, nd))],
            [-jinv @ so.K, -jinv @ so.B, jinv @ so.G],
            [np.zeros((nd, n)), -inv_l @ np.diag([d.back_emf_constant for d in self.drives]) @ e.T,
             -inv_l @ np.diag([d.resistance for d in self.drives])],
        ])
        bu = np.vstack([np.zeros((2 * n, nc)), inv_l @ self.command_map])
        bd = np.vstack([np.zeros((n, nw)), jinv @ so.Gd, np.zeros((nd, nw))])
        return a, np.hstack([bu, bd])

    def signals(self, names: Sequence[str] | None = None) -> dict[str, Signal]:
        """Every available output by name: states, accelerations, spring deflections and
        torques, winding currents; each a row ``y = C x + D u`` with its unit.

        Parameters
        ----------
        names : sequence of str, optional
            Only these outputs (each must be one of :attr:`output_names`); their rows alone are
            computed (a sweep run's engine needs a few). Default: every output.

        Returns
        -------
        dict of str to Signal
            Output name → its ``c`` row over the states, ``d`` row over the inputs and unit
            (``"rad"``, ``"rad/s"``, ``"rad/s^2"``, ``"m"``, ``"N*m"``, ``"N"``, ``"A"`` or an
            extra signal's own), in the order states, accelerations, springs, currents, extra
            (with ``names``: that order, restricted to them). The rows are read-only and
            computed once per model (models are immutable); the dict is a new one at every call.

        Raises
        ------
        SignalNameError
            For a name in ``names`` that is not an output of the model.
        """
        known = self.__dict__.get("_signals")
        if known is None:
            known = self.__dict__.get("_signal_row_cache")
            if known is None:
                known = {}
                object.__setattr__(self, "_signal_row_cache", known)  # not a field: eq, repr and replace ignore it
            table = self._signal_table()
            wanted = table if names is None else set(names)
            unknown = sorted(set(wanted) - set(table))
            if unknown:
                raise SignalNameError(f"model {self.name!r} has no outputs {unknown}; outputs: {list(table)}")
            missing = [k for k in table if k in wanted and k not in known]
            if missing:
                known.update(self._signal_rows(missing))
            if len(known) == len(table):
                known = {k: known[k] for k in table}
                object.__setattr__(self, "_signals", known)
            else:
                return {k: known[k] for k in table if k in wanted}
        if names is None:
            return dict(known)
        unknown = sorted(set(names) - set(known))
        if unknown:
            raise SignalNameError(f"model {self.name!r} has no outputs {unknown}; outputs: {list(known)}")
        wanted = set(names)
        return {k: v for k, v in known.items() if k in wanted}

    def _signal_table(self) -> dict[str, tuple[str, str, Any]]:
        """Every output's (unit, kind, what the kind reads), in the order of :meth:`signals` (no rows computed)."""
        known = self.__dict__.get("_signal_kinds")
        if known is not None:
            return known
        n = self.n_coordinates
        table: dict[str, tuple[str, str, Any]] = {}
        for i, s in enumerate(self.state_names):
            table[s] = ("rad" if i < n else ("rad/s" if i < 2 * n else "A"), "state", i)
        for i, q in enumerate(self.coordinates):
            table[f"{q}_ddot"] = ("rad/s^2", "acceleration", i)
        for sp in self.springs:
            table[f"delta_{sp.name}"] = ("m" if sp.linear else "rad", "deflection", sp)
            table[sp.output_name] = ("N" if sp.linear else "N*m", "spring torque", sp)
        if self.electrical != "voltage_inductance":
            for j, d in enumerate(self.drives):
                table[f"i_{d.name}"] = ("A", "current", j)
        for sig in self.extra_signals:
            table[sig.name] = (sig.unit, "extra", sig)
        object.__setattr__(self, "_signal_kinds", table)  # not a field: eq, repr and replace ignore it
        return table

    def _signal_rows(self, names: Sequence[str]) -> dict[str, Signal]:
        """The :class:`Signal` of each of ``names`` (outputs of :meth:`_signal_table`), rows read-only."""
        table = self._signal_table()
        n, nx = self.n_coordinates, len(self.state_names)
        nu = len(self.command_names) + len(self.disturbance_names)
        a = b = None
        out: dict[str, Signal] = {}
        for name in names:
            unit, kind, what = table[name]
            if kind == "state":
                c = np.zeros(nx)
                c[what] = 1.0
                dd = np.zeros(nu)
            elif kind == "acceleration":
                if a is None:
                    a, b = self.abcd_states()
                c, dd = a[n + what].copy(), b[n + what].copy()
            elif kind == "deflection":
                c, dd = np.zeros(nx), np.zeros(nu)
                c[:n] = what.coefficients
            elif kind == "spring torque":
                c, dd = np.zeros(nx), np.zeros(nu)
                c[:n] = what.stiffness * what.coefficients
                c[n:2 * n] = what.damping * what.coefficients
            elif kind == "current":
                # algebraic current: torque mode i = τ/(N K_t); voltage mode i = (V − N K_b θm')/R_m
                d = self.drives[what]
                c, dd = np.zeros(nx), np.zeros(nu)
                dd[: len(self.command_names)] = self.command_map[what]
                if self.electrical == "torque":
                    dd /= d.torque_constant
                else:
                    c[n + self.drive_coordinates[what]] = -d.back_emf_constant / d.resistance
                    dd /= d.resistance
            else:  # an extra signal: its rows over the mechanical states, padded to every state
                c = np.zeros(nx)
                c[: 2 * n] = what.c
                dd = np.array(what.d, dtype=float).reshape(nu)
            c.setflags(write=False)
            dd.setflags(write=False)
            out[name] = Signal(name, c, dd, unit)
        return out

    @property
    def output_names(self) -> tuple[str, ...]:
        """All output names ``ss()`` accepts."""
        return tuple(self._signal_table())

    def signal_units(self) -> dict[str, str]:
        """SI unit of every state, input and output name.

        Returns
        -------
        dict of str to str
            Name → unit string (commands ``"N*m"`` in torque mode, else ``"V"``; disturbances
            ``"N*m"``).
        """
        units = {name: row[0] for name, row in self._signal_table().items()}
        cmd_unit = "N*m" if self.electrical == "torque" else "V"
        units.update({c: cmd_unit for c in self.command_names})
        units.update({d: "N*m" for d in self.disturbance_names})
        return units

    def ss(self, outputs: Sequence[str] | str | None = None) -> control.StateSpace:
        """First-order model as a named ``control.StateSpace``.

        Parameters
        ----------
        outputs : sequence of str, optional
            Output names (see :attr:`output_names`); default: the states.

        Returns
        -------
        control.StateSpace
            States ``[q, q_dot(, i)]``, inputs ``commands + disturbances``.
        """
        a, b = self.abcd_states()
        sig = self.signals()
        if outputs is None:
            outputs = self.state_names
        elif isinstance(outputs, str):
            outputs = [outputs]
        unknown = [o for o in outputs if o not in sig]
        if unknown:
            raise SignalNameError(f"model {self.name!r}: unknown output(s) {unknown}; valid outputs: {list(sig)}")
        c = np.array([sig[o].c for o in outputs]).reshape(len(outputs), a.shape[0])
        d = np.array([sig[o].d for o in outputs]).reshape(len(outputs), b.shape[1])
        import control  # python-control on first use: reading a plant file (compliantctl plants, show) stays light
        return control.ss(a, b, c, d, states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(outputs), name=self.name)

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies [rad/s] from K v = ω² J v (ascending, rigid modes 0).

        Returns
        -------
        ndarray, shape (n,)
            ω_i = √λ_i of the generalised eigenvalues of (K, J), ascending [rad/s]; negative
            eigenvalues (an unstable K) are clipped to 0, and so are those within the round-off
            n ε max|λ| of zero (rigid modes come out exactly 0).

        Notes
        -----
        With K symmetric and J symmetric positive definite (every shipped plant) the pencil is
        reduced by the Cholesky factor J = L Lᵀ to the symmetric eigenproblem of L⁻¹ K L⁻ᵀ
        (Golub and Van Loan, *Matrix Computations*, 4th ed., § 8.7.2), solved by NumPy:
        ``compliantctl show`` loads no SciPy. Any other pencil goes to QZ (``scipy.linalg.eigvals``).
        """
        k, j = np.asarray(self.stiffness, dtype=float), np.asarray(self.inertia, dtype=float)
        lam = None
        if all(np.max(np.abs(m - m.T), initial=0.0) <= 1e-12 * np.max(np.abs(m), initial=0.0) for m in (k, j)):
            try:
                chol = np.linalg.cholesky(j)
            except np.linalg.LinAlgError:  # J not positive definite: QZ below
                chol = None
            if chol is not None:
                inv = np.linalg.solve(chol, np.eye(len(j)))
                lam = np.linalg.eigvalsh(inv @ (0.5 * (k + k.T)) @ inv.T)
        if lam is None:
            from scipy.linalg import eigvals  # start-up: SciPy (~0.3 s) only for a pencil NumPy cannot reduce

            lam = np.real(eigvals(k, j))
        lam = np.sort(lam)
        lam[np.abs(lam) <= lam.size * np.finfo(float).eps * max(float(np.max(np.abs(lam), initial=0.0)), 1e-300)] = 0.0
        return np.sqrt(np.clip(lam, 0.0, None))

    def rebuilt(self, **changes: Any) -> "CompliantModel":
        """The model for the same plant with parameters changed (any value, any type).

        Nested parameters use ``__`` paths: ``rebuilt(load__inertia=0.1)``. For typed,
        recordable changes (a scale, a stiffness segment, an operating torque that also moves
        the springs' operating torque) use :func:`compliantctl.plants.changes.apply_changes`.

        Parameters
        ----------
        **changes
            Parameter path (``__`` between the levels of the parameter object) → new value, in
            SI units as the parameter objects hold them.

        Returns
        -------
        CompliantModel
            The builder's model for the changed parameters; ``self`` is unchanged.

        Raises
        ------
        ParameterError
            If the model was not made by a builder, a path does not exist, or a value is not
            physical (the parameter objects check it).
        """
        if self.builder is None or self.params is None:
            raise ParameterError(f"model {self.name!r} was not made by a builder; it cannot be rebuilt")
        params = self.params
        for path, value in changes.items():
            params = replaced(params, path, value)
        return self.builder(params)
