"""The nonlinear plant as CasADi expressions: ẋ = f(x, u, d) and its named signals.

Plant values enter as symbols (:class:`ParameterPack`) with the sparsity of their non-zeros,
so the generated code exploits the structure and takes the values as an input: a parameter
sweep reuses one compiled step. The equations are those of
:mod:`compliantctl.verify.engine.nonlinear_plant`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .no_graph import NO_GRAPH, PLACEHOLDER, algebra
from .nonlinear_plant import NonlinearPlant, gap_curve_torque

__all__ = ["ParameterPack", "Split", "symbolic_dynamics", "dynamics_with_parts", "actuator_split", "generic_split",
           "output_rows"]


class ParameterPack:
    """Numeric plant data as CasADi symbols with the sparsity of their non-zeros.

    The compiled step takes the values as one input vector, so a plant with changed values
    (a sweep) reuses the compiled code; :attr:`signature` changes only with the structure
    (shapes, non-zero patterns, which effects exist).

    A values-only pack (``symbolic=False``) registers the same values and signature and
    builds no graph: its symbols and :attr:`ca` are the inert
    :class:`~compliantctl.verify.engine.no_graph.Placeholder` of
    :data:`~compliantctl.verify.engine.no_graph.NO_GRAPH`, so the builders that take their
    algebra from the pack (``ca = pack.ca``) run as a cheap pass that only collects the values
    (a sweep run with the compiled step already at hand).

    Parameters
    ----------
    symbolic : bool
        Build CasADi symbols (default) or register the values only.
    """

    def __init__(self, symbolic: bool = True) -> None:
        if symbolic:
            import casadi as ca  # casadi (~90 ms to import): only when a plant is built symbolically (start-up time)
            self._ca: Any = ca
        else:
            self._ca = NO_GRAPH
        self.symbolic = symbolic
        self.symbols: list[Any] = []
        self.values: list[np.ndarray] = []
        self.signature: list[Any] = []

    @property
    def ca(self) -> Any:
        """The algebra of this pack's symbols: ``casadi``, or ``NO_GRAPH`` for a values-only pack."""
        return self._ca

    def matrix(self, name: str, value: Any) -> Any:
        """An SX matrix with the non-zero pattern of ``value`` (structural zeros are free).

        Its non-zeros are registered as inputs (values, symbols, signature); an empty
        ``value`` registers nothing.

        Parameters
        ----------
        name : str
            Name of the symbol.
        value : array_like
            Scalar, vector (a column) or matrix of plant values (SI).

        Returns
        -------
        SX
            Matrix of the shape of ``value`` (a vector as a column), symbolic where it is non-zero.
        """
        ca = self._ca
        a = np.array(value, dtype=float)
        if a.size == 0:
            return ca.SX(*(a.shape if a.ndim == 2 else (0, 1)))
        a = a.reshape(a.shape[0], -1) if a.ndim else a.reshape(1, 1)
        if not self.symbolic:  # one matrix is a group of its own: the same bytes register the same
            return self.group(f"matrix {name}", (a.shape, a.tobytes()), lambda: self._values_only_matrix(name, a))
        rows, cols = np.nonzero(a)
        sp = ca.Sparsity.triplet(a.shape[0], a.shape[1], [int(r) for r in rows], [int(c) for c in cols])
        sym = ca.SX.sym(name, sp)
        ri, ci = sp.get_triplet()
        self.symbols.append(ca.vertcat(*sym.nonzeros()) if sp.nnz() else ca.SX(0, 1))
        self.values.append(a[np.array(ri, dtype=int), np.array(ci, dtype=int)] if sp.nnz() else np.zeros(0))
        self.signature.append((name, a.shape, tuple(ri), tuple(ci)))
        return sym

    def _values_only_matrix(self, name: str, a: np.ndarray) -> Any:
        """:meth:`matrix` of a values-only pack: CasADi's triplet order is column-major (its compressed columns)."""
        rows, cols = np.nonzero(a)
        order = np.lexsort((rows, cols))
        ri, ci = rows[order], cols[order]
        self.symbols.append(self._ca.SX(0, 1))
        self.values.append(a[ri, ci] if ri.size else np.zeros(0))
        self.signature.append((name, a.shape, tuple(ri.tolist()), tuple(ci.tolist())))
        return self._ca.SX(*a.shape)

    def scalar(self, name: str, value: float) -> Any:
        """An SX scalar (a structural 0 when ``value`` is 0).

        Parameters
        ----------
        name : str
            Name of the symbol.
        value : float
            Plant value (SI); a non-zero value is registered as an input.

        Returns
        -------
        SX
            A scalar symbol, or a structural zero.
        """
        ca = self._ca
        value = float(value)
        # the common case, without the sparsity machinery of `matrix` (sweeps rebuild often)
        if value == 0.0:
            self.signature.append((name, (1, 1), (), ()))
            return ca.SX(1, 1)[0, 0] if self.symbolic else PLACEHOLDER
        sym = ca.SX.sym(name) if self.symbolic else PLACEHOLDER
        self.symbols.append(sym)
        self.values.append(np.array([value]))
        self.signature.append((name, (1, 1), (0,), (0,)))
        return sym

    def flag(self, name: str, value: Any) -> None:
        """Record a structural choice in the signature.

        Parameters
        ----------
        name : str
            Name of the choice.
        value : object
            The choice (hashable by ``repr``); it adds no input.
        """
        self.signature.append((name, value))

    def dense(self, name: str, value: Any) -> Any:
        """A dense SX matrix (every entry an input, column-major): for the C driver's loops.

        Parameters
        ----------
        name : str
            Name of the symbol.
        value : array_like
            Matrix of values (a scalar or vector is read as a row by ``np.atleast_2d``).

        Returns
        -------
        SX
            Fully symbolic matrix of the shape of ``value``.
        """
        ca = self._ca
        a = np.atleast_2d(np.array(value, dtype=float))
        sym = ca.SX.sym(name, a.shape[0], a.shape[1])
        self.symbols.append(ca.vec(sym) if self.symbolic else sym)
        self.values.append(a.ravel(order="F"))
        self.signature.append((name, a.shape, "dense"))
        return sym

    def group(self, name: str, key: Any, build: Any) -> Any:
        """Register a group of values that are a function of ``key`` alone; remembered in a values-only pass.

        A symbolic pack always runs ``build()``. A values-only pack replays the registrations
        (symbols, values, signature) and the result of the last ``build()`` run under ``name``
        in this process when that run's key equals ``key``, and runs ``build()`` otherwise
        (remembering it): a sweep run recomputes only the groups whose inputs its drawn values
        changed. The replayed values are those the same code computed from equal inputs, so
        the values vector is the same bit for bit — provided ``key`` holds every number
        ``build`` reads (arrays as bytes; a float compared by ``==`` is safe where it is
        registered as it is, since ``scalar`` registers -0.0 and 0.0 alike).

        Parameters
        ----------
        name : str
            The group's slot (one remembered build per name, e.g. ``"drive0"``).
        key : tuple
            Everything ``build`` reads, comparable with ``==`` (no arrays: their bytes).
        build : callable
            ``build() -> result``: registers the group's values with this pack. In a
            values-only pass its result holds only placeholders and plain data (it is handed
            out again as it is: the caller must not change it).

        Returns
        -------
        object
            ``build()``'s result (or the remembered one).
        """
        if self.symbolic:
            return build()
        known = _GROUPS.get(name)
        if known is not None and known[0] == key:
            _, symbols, values, signature, result = known
            self.symbols += symbols
            self.values += values
            self.signature += signature
            return result
        marks = (len(self.symbols), len(self.values), len(self.signature))
        result = build()
        values = self.values[marks[1]:]
        for v in values:
            v.setflags(write=False)  # handed to later runs: nobody may change them
        _GROUPS[name] = (key, self.symbols[marks[0]:], values, self.signature[marks[2]:], result)
        return result

    def offset(self) -> int:
        """Number of values registered so far (where the next symbol starts in :meth:`numeric`).

        Returns
        -------
        int
            Length of :meth:`numeric` at this point.
        """
        return int(sum(v.size for v in self.values))

    def vector(self) -> Any:
        """Every registered symbol as one input vector, in registration order.

        Returns
        -------
        SX, shape (offset(),)
            The symbols whose values :meth:`numeric` holds.
        """
        ca = self._ca
        return ca.vertcat(*self.symbols) if self.symbols else ca.SX(0, 1)

    def numeric(self) -> np.ndarray:
        """The registered values, in the order of :meth:`vector`.

        Returns
        -------
        ndarray, shape (offset(),)
            Plant values (SI) to pass as the parameter input.
        """
        return np.concatenate(self.values) if self.values else np.zeros(0)


#: The last values-only build of each group (:meth:`ParameterPack.group`), by name: (key, symbols, values,
#: signature, result).
_GROUPS: dict[str, tuple[Any, list, list, list, Any]] = {}


@dataclass(frozen=True)
class Split:
    """The plant as the integrator uses it: the linear part's remainder, built without the linear part.

    Attributes
    ----------
    xdot : SX, shape (nx,)
        f(x, u, d) as the signals see it (the actuator plant's exact f).
    signals : dict of str to SX
        Named signals at (x, u, d).
    remainder : SX, shape (nx − n,)
        Rows of g = f − A x − B [u; d] below the positions (those are zero: q' = v in both),
        computed from the nonlinear elements only (the linear terms cancel analytically instead
        of numerically); may depend on ``aux``.
    aux : SX, shape (k,)
        Symbols the remainder takes besides (x, u, d): terms frozen over one integration step.
    aux_at : SX, shape (k,)
        Their value as a function of the state symbol ``x`` (evaluated at the step's midpoint).
    """

    xdot: Any
    signals: dict
    remainder: Any
    aux: Any
    aux_at: Any


def symbolic_dynamics(plant: NonlinearPlant, pack: ParameterPack, x: Any, u: Any, d: Any) -> tuple[Any, dict]:
    """ẋ = f(x, u, d) of the nonlinear plant as CasADi SX, and named auxiliary signals.

    (:func:`actuator_split` gives the same plant with the integrator's remainder.)

    Parameters
    ----------
    plant : NonlinearPlant
    pack : ParameterPack
        Collects the plant values as symbols.
    x : SX, shape (nx,)
        State ordered as :attr:`NonlinearPlant.state_names`.
    u : SX, shape (n_commands,)
        Commands (after the controller's delay; saturation happens here).
    d : SX, shape (n_disturbances,)
        Load torques [N m].

    Returns
    -------
    xdot : SX, shape (nx,)
    signals : dict of str to SX
        ``q_ddot``, spring deflections and torques, currents, motor voltages and torques,
        friction and cogging torques, saturation flags.
    """
    xdot, sig, _ = dynamics_with_parts(plant, pack, x, u, d)
    return xdot, sig


def dynamics_with_parts(plant: NonlinearPlant, pack: ParameterPack, x: Any, u: Any, d: Any,
                        deflection_corrections: dict | None = None) -> tuple[Any, dict, dict]:
    """f, its signals, and the parts of the remainder: J⁻¹, the residual force and winding voltages.

    ``deflection_corrections`` (spring name → (Δδ, Δδ') SX) moves the deflection and rate a
    nonlinear spring's law sees away from the linear c·q, c·q' (the closed chain of double
    support); the linear model's value k δ + b δ' stays at c·q.

    Parameters
    ----------
    plant : NonlinearPlant
        The plant whose dynamics are built.
    pack : ParameterPack
        Where the plant's numbers come from (constants or symbolic parameters).
    x, u, d : casadi.SX
        State (rad, rad/s, A), commands (V or N·m) and loads (N·m).
    deflection_corrections : dict, optional
        Spring name → (Δδ rad, Δδ' rad/s) added to the deflection a nonlinear spring's law sees.

    Returns
    -------
    tuple
        (ẋ, signals by name, parts of the remainder by name).
    """
    ca = pack.ca  # casadi, or the values-only stand-in (no graph)
    model = plant.model
    n = model.n_coordinates
    q, v = x[:n], x[n:2 * n]
    jinv = pack.matrix("inertia_inv", plant.inertia_inv)
    res_force = ca.SX(n, 1)  # Σ (nonlinear − linear-model) element torques
    res_current = []
    frozen, frozen_at = [], []  # remainder terms taken at the step's mid-point (Split.aux)
    force = -ca.mtimes(pack.matrix("stiffness_rest", plant.stiffness_rest), q) \
        - ca.mtimes(pack.matrix("damping_rest", plant.damping_rest), v)
    if len(model.disturbance_names):
        force = force + ca.mtimes(pack.matrix("disturbance_matrix", model.disturbance_matrix), d)
    sig: dict[str, Any] = {}
    for j, s in enumerate(plant.springs):
        corrected = bool(deflection_corrections) and s.name in deflection_corrections
        key = (s.name, s.output_name, s.coefficients.shape, s.coefficients.tobytes(), s.stiffness, s.damping, s.curve,
               s.half_gap, s.corner, s.operating_torque, s.operating_deflection, corrected)
        force_j, res_j, sig_j = pack.group(f"spring{j}", key, lambda: _spring_terms(
            pack, j, s, q, v, deflection_corrections[s.name] if corrected else None))
        force, res_force = force - force_j, res_force + res_j
        sig.update(sig_j)
    cmd = ca.mtimes(pack.matrix("command_map", model.command_map), u)
    currents_dot = []
    for j, dr in enumerate(plant.drives):
        # the holding current is a group of its own: the trim's roundoff moves it with every drawn
        # plant, while the drive's constants stay (registered first, so the rest can be replayed)
        i0 = pack.group(f"drive{j}_trim", (dr.holding_current,),
                        lambda: pack.scalar(f"drive{j}_i0", dr.holding_current))
        tanh = plant.options.friction_model == "tanh"
        averaged = plant.options.cogging_average and dr.cogging_amplitude != 0
        key = (dr.name, dr.coordinate, dr.torque_constant, dr.back_emf_constant, dr.resistance, dr.inductance,
               dr.supply_voltage, dr.peak_current, dr.coulomb_torque, dr.friction_velocity if tanh else None,
               dr.cogging_amplitude, dr.cogging_wavenumber, dr.holding_current == 0.0, plant.electrical,
               plant.options.friction_model, plant.options.cogging_average, plant.step if averaged else None, n)
        terms = pack.group(f"drive{j}", key, lambda: _drive_terms(plant, pack, j, dr, x, cmd[j], i0))
        sig.update(terms.signals)
        currents_dot += terms.current_rate
        res_current += terms.residual_current
        frozen += terms.frozen
        frozen_at += terms.frozen_at
        e = np.zeros(n)
        e[dr.coordinate] = 1.0
        force = force + ca.DM(e) * terms.force
        res_force = res_force + ca.DM(e) * terms.residual_force
    qdd = ca.mtimes(jinv, force)
    if plant.options.friction_model == "stick_slip":
        # reported friction: sliding F_c sign(v); at rest the torque that holds the motor
        for j, dr in enumerate(plant.drives):
            if dr.coulomb_torque > 0:
                ci = dr.coordinate
                fc = pack.scalar(f"drive{j}_Fc_report", dr.coulomb_torque)
                hold = qdd[ci] / jinv[ci, ci]
                sig[f"tau_friction_{dr.name}"] = ca.if_else(v[ci] != 0, fc * ca.sign(v[ci]),
                                                            ca.fmin(ca.fmax(hold, -fc), fc))
    for i, name in enumerate(model.coordinates):
        sig[f"{name}_ddot"] = qdd[i]
    xdot = ca.vertcat(v, qdd, *currents_dot)
    return xdot, sig, {"inertia_inv": jinv, "residual_force": res_force, "force": force,
                       "residual_current": ca.vertcat(*res_current) if res_current else ca.SX(0, 1),
                       "aux": ca.vertcat(*frozen) if frozen else ca.SX(0, 1),
                       "aux_at": ca.vertcat(*frozen_at) if frozen else ca.SX(0, 1)}


@dataclass(frozen=True)
class _DriveTerms:
    """One drive's part of the dynamics (:func:`_drive_terms`): its signals and the terms it adds."""

    signals: dict
    force: Any
    residual_force: Any
    current_rate: tuple
    residual_current: tuple
    frozen: tuple
    frozen_at: tuple


def _drive_terms(plant: NonlinearPlant, pack: ParameterPack, j: int, dr: Any, x: Any, cmd_j: Any,
                 i0: Any) -> _DriveTerms:
    """Drive ``j``'s torque on its coordinate, its winding and its signals, about its holding current ``i0``.

    Reads the drive's constants (not its holding current), the electrical mode, the friction
    model, the cogging average and the step: the key of its group.
    """
    ca = pack.ca
    n = plant.model.n_coordinates
    q, v = x[:n], x[n:2 * n]
    sig: dict[str, Any] = {}
    currents_dot: list[Any] = []
    res_current: list[Any] = []
    ci = dr.coordinate
    w = v[ci]
    nkt = pack.scalar(f"drive{j}_NKt", dr.torque_constant)
    pack.flag(f"drive{j}_electrical", plant.electrical)
    vsat_on = math.isfinite(dr.supply_voltage) and plant.electrical != "torque"
    ilim_on = math.isfinite(dr.peak_current)
    pack.flag(f"drive{j}_limits", (vsat_on, ilim_on))
    ipk = pack.scalar(f"drive{j}_ipeak", dr.peak_current) if ilim_on else None
    # the holding current i0 (and V0 = R i0): currents, voltages and limits are totals, the
    # command and the winding-current state are deviations from the trim
    if plant.electrical == "torque":
        i_raw = i0 + cmd_j / nkt
        tau_lin = cmd_j
        sig[f"V_motor_{dr.name}"] = ca.SX(0.0)
        sig[f"V_motor_{dr.name}_total"] = ca.SX(0.0)
    else:
        r = pack.scalar(f"drive{j}_R", dr.resistance)
        volt = r * i0 + cmd_j
        if vsat_on:
            vs = pack.scalar(f"drive{j}_Vsup", dr.supply_voltage)
            sig[f"sat_voltage_{dr.name}"] = ca.if_else(ca.fabs(volt) > vs, 1.0, 0.0)
            volt = ca.fmin(ca.fmax(volt, -vs), vs)
        sig[f"V_motor_{dr.name}_total"] = volt
        sig[f"V_motor_{dr.name}"] = volt - r * i0
        nkb = pack.scalar(f"drive{j}_NKb", dr.back_emf_constant)
        if plant.electrical == "voltage":
            i_raw = (volt - nkb * w) / r
            tau_lin = nkt * (cmd_j - nkb * w) / r
        else:
            i_raw = i0 + x[2 * n + j]
            tau_lin = nkt * x[2 * n + j]
            lind = pack.scalar(f"drive{j}_L", dr.inductance)
            currents_dot.append((volt - r * i_raw - nkb * w) / lind)
            res_current.append((volt - r * i0 - cmd_j) / lind)
    i_out = ca.fmin(ca.fmax(i_raw, -ipk), ipk) if ilim_on else i_raw
    if ilim_on:
        # ">= (1 - 1e-9)": with inductance the projected state sits exactly on the limit
        sig[f"sat_current_{dr.name}"] = ca.if_else(ca.fabs(i_raw) >= ipk * (1 - 1e-9), 1.0, 0.0)
    sig[f"i_{dr.name}_total"] = i_out
    sig[f"i_{dr.name}"] = i_out - i0
    sig[f"i_raw_{dr.name}"] = i_raw
    tau_m = nkt * (i_out - i0)
    pack.flag(f"drive{j}_friction_cogging", (dr.coulomb_torque > 0, dr.cogging_amplitude != 0))
    tau_f = ca.SX(0.0)
    pack.flag(f"drive{j}_friction_model", plant.options.friction_model)
    if dr.coulomb_torque > 0 and plant.options.friction_model == "tanh":
        tau_f = pack.scalar(f"drive{j}_Fc", dr.coulomb_torque) * ca.tanh(
            w / pack.scalar(f"drive{j}_vs", dr.friction_velocity))
    tau_c = ca.SX(0.0)
    pack.flag(f"drive{j}_cogging_average", plant.options.cogging_average)
    if dr.cogging_amplitude != 0:
        kq = pack.scalar(f"drive{j}_cogk", dr.cogging_wavenumber)
        tau_c = pack.scalar(f"drive{j}_cog", dr.cogging_amplitude) * ca.sin(kq * q[ci])
        if plant.options.cogging_average:
            # mean over the step along q + w s, |s| <= h/2: sin(k q) sinc(k w h/2)
            arg = 0.5 * kq * w * pack.scalar("step_cogging", plant.step)
            tau_c = tau_c * ca.if_else(ca.fabs(arg) < 1e-4, 1 - arg * arg / 6, ca.sin(arg) / arg)
    sig[f"tau_motor_{dr.name}"] = tau_m
    sig[f"tau_friction_{dr.name}"] = tau_f
    sig[f"tau_cogging_{dr.name}"] = tau_c
    tau_c_step = tau_c
    frozen, frozen_at = [], []
    if dr.cogging_amplitude != 0 and plant.options.cogging_average:
        # the step's mean cogging torque, taken once at the step's mid-point: constant over
        # the RK4 stages (O(h²) from the stage-wise mean, one sine per step instead of eight)
        tau_c_step = ca.SX.sym(f"cogging{j}")
        frozen.append(tau_c_step)
        frozen_at.append(tau_c)
    return _DriveTerms(signals=sig, force=tau_m - tau_f - tau_c, residual_force=tau_m - tau_f - tau_c_step - tau_lin,
                       current_rate=tuple(currents_dot), residual_current=tuple(res_current), frozen=tuple(frozen),
                       frozen_at=tuple(frozen_at))


def _spring_terms(pack: ParameterPack, j: int, s: Any, q: Any, v: Any, correction: Any) -> tuple[Any, Any, dict]:
    """Spring ``j``'s force c τ_s, its residual c (k δ + b δ' − τ_s) and its signals (reads only ``s``).

    The values are registered first; the expressions are a group keyed by the structure alone
    (:func:`_spring_expressions`), which a values-only pass replays: a sweep run that draws a
    spring's values registers them and builds nothing.
    """
    c = pack.matrix(f"spring{j}_c", s.coefficients.reshape(1, -1))
    segs = [pack.scalar(f"spring{j}_K{i}", k) for i, k in enumerate(s.segment_stiffnesses)]
    breaks = [pack.scalar(f"spring{j}_phi{i}", p) for i, p in enumerate(s.break_deflections)]
    x0 = pack.scalar(f"spring{j}_x0", s.operating_deflection)
    pack.flag(f"spring{j}_backlash", s.half_gap > 0)
    gap = (pack.scalar(f"spring{j}_h", s.half_gap), pack.scalar(f"spring{j}_eps", s.corner)) if s.half_gap > 0 \
        else None
    b_s = pack.scalar(f"spring{j}_b", s.damping)
    t0 = pack.scalar(f"spring{j}_T0", s.operating_torque)
    # the linear part carries k δ + b δ' with k the tangent stiffness it was built with
    k_s = pack.scalar(f"spring{j}_k", s.stiffness)
    key = (s.output_name, len(segs), len(breaks), gap is not None, correction is not None)
    return pack.group(f"spring{j}_expressions", key, lambda: _spring_expressions(
        pack.ca, s.output_name, c, segs, breaks, x0, gap, b_s, t0, k_s, q, v, correction))


def _spring_expressions(ca: Any, output_name: str, c: Any, segs: list, breaks: list, x0: Any, gap: Any, b_s: Any,
                        t0: Any, k_s: Any, q: Any, v: Any, correction: Any) -> tuple[Any, Any, dict]:
    """The expressions of :func:`_spring_terms` from its registered values (reads no plant value)."""
    delta, rate = ca.mtimes(c, q), ca.mtimes(c, v)
    felt, felt_rate = delta, rate
    if correction is not None:
        felt = delta + correction[0]
        felt_rate = rate + correction[1]
    elastic, contact = gap_curve_torque(x0 + felt, segs, breaks, gap, ca)
    tau = elastic - t0 + b_s * contact * felt_rate
    residual = c.T * (k_s * delta + b_s * rate - tau)
    return c.T * tau, residual, {output_name: tau, f"{output_name}_contact": contact}


def actuator_split(plant: NonlinearPlant, pack: ParameterPack, x: Any, u: Any, d: Any) -> Split:
    """:class:`Split` of the nonlinear plant: f and g = J⁻¹ r_F, L⁻¹ r_V from the nonlinear elements.

    r_F is Σ_s c_s (k_s δ_s + b_s δ'_s − τ_s) + Σ_j e_j (τ_drive,j − τ_lin,j): each spring's and
    drive's torque minus its linear-model value (k_s the tangent stiffness the linear part
    carries); r_V = (sat(V) − V) per winding. The linear springs and dampers cancel exactly, so
    the remainder costs a few operations per element instead of two dense products. The
    averaged cogging torque (option ``cogging_average``) is the step's mean: it is frozen over
    the step at its mid-point (``aux``).

    Parameters
    ----------
    plant : NonlinearPlant
        The plant.
    pack : ParameterPack
        Where the plant's values are registered as symbols.
    x, u, d : SX
        State, command and disturbance symbols (SI).

    Returns
    -------
    Split
        f, the named signals, the remainder g below the positions and the frozen terms.
    """
    ca = pack.ca  # casadi, or the values-only stand-in (no graph)
    xdot, sig, parts = dynamics_with_parts(plant, pack, x, u, d)
    n = plant.model.n_coordinates
    remainder = ca.vertcat(ca.mtimes(parts["inertia_inv"], parts["residual_force"]), parts["residual_current"])
    assert not pack.symbolic or remainder.shape[0] == len(plant.state_names) - n
    return Split(xdot=xdot, signals=sig, remainder=remainder, aux=parts["aux"], aux_at=parts["aux_at"])


#: The builder takes its algebra from the pack: it runs as a values-only pass (no graph).
actuator_split.values_only = True  # type: ignore[attr-defined]


def generic_split(dynamics: Any) -> Any:
    """A :class:`Split` builder from any f with :func:`symbolic_dynamics`' signature.

    The remainder is formed numerically, g = f − A x − B [u; d] with (A, B) the plant's
    linear part, every term of f evaluated at every RK4 stage (nothing frozen): the reference
    the faster splits are checked against.

    Parameters
    ----------
    dynamics : callable
        ``(plant, pack, x, u, d) -> (xdot, signals)``, as :func:`symbolic_dynamics`.

    Returns
    -------
    callable
        ``(plant, pack, x, u, d) -> Split``, with no frozen terms (``aux`` empty).
    """
    def build(plant: NonlinearPlant, pack: ParameterPack, x: Any, u: Any, d: Any) -> Split:
        import casadi as ca  # casadi (~90 ms to import): only when a plant is built symbolically (start-up time)
        xdot, sig = dynamics(plant, pack, x, u, d)
        n = plant.model.n_coordinates
        a_lin, b_lin = plant.linear_part()
        c = ca.vertcat(u, d)
        rest = xdot[n:] - ca.mtimes(pack.matrix("A_lin_rows", a_lin[n:]), x) \
            - ca.mtimes(pack.matrix("B_lin_rows", b_lin[n:]), c)
        return Split(xdot=xdot, signals=sig, remainder=rest, aux=ca.SX(0, 1), aux_at=ca.SX(0, 1))
    return build


def output_rows(plant: NonlinearPlant, pack: ParameterPack, x, u, d, sig: dict, linear: Any = None) -> dict:
    """Every model output (nonlinear where the plant is) plus the plant's extra signals, as SX.

    Model outputs the nonlinear plant computes (spring torques, currents, accelerations) come
    from ``sig``; the others are the model's linear rows ``c x + d [u; d]`` (only those named
    in ``linear`` when it is given: the engine computes the others after the run);
    ``tau_<spring>_total`` adds the operating torque. Every plant value the rows read (the
    linear rows' entries, the operating torques) is registered with ``pack``, never written
    into the graph as a constant: the generated code is then the same for every plant of one
    structure (a compiled run serves a sweep's plants with their own values, and two
    processes that first meet different plants generate the same source).

    Parameters
    ----------
    plant : NonlinearPlant
        The plant.
    pack : ParameterPack
        Where the rows' values are registered (the split's pack).
    x, u, d : SX
        State, command and disturbance symbols (SI).
    sig : dict of str to SX
        Signals of the nonlinear split (:attr:`Split.signals`).
    linear : collection of str, optional
        The linear rows to build; default all.

    Returns
    -------
    dict of str to SX
        Output name to expression (SI): model outputs, states that are outputs,
        ``tau_<spring>_total`` [N m] and every other signal of ``sig``.
    """
    ca = pack.ca  # casadi, or the values-only stand-in (no graph)
    model = plant.model
    out: dict[str, Any] = {}
    nxm = len(model.state_names)
    uu = ca.vertcat(u, d)
    n_inputs = len(model.command_names) + len(model.disturbance_names) if ca is NO_GRAPH else uu.numel()
    names = model.output_names
    rows = model.signals([name for name in names if name not in sig and name not in plant.state_names
                          and (linear is None or name in linear)])  # only the rows built here are computed
    for name in names:
        if name in sig:
            out[name] = sig[name]
        elif name in plant.state_names:
            out[name] = x[plant.state_names.index(name)]
        elif name in rows:
            s = rows[name]
            c = pack.matrix(f"row_{name}_c", np.asarray(s.c, dtype=float).reshape(1, -1))
            dd = pack.matrix(f"row_{name}_d", np.asarray(s.d, dtype=float).reshape(1, -1)) if n_inputs else None
            out[name] = ca.mtimes(c, x[:nxm]) + (ca.mtimes(dd, uu) if n_inputs else 0)
    for j, s in enumerate(plant.springs):
        out[f"{s.output_name}_total"] = sig[s.output_name] + pack.scalar(f"spring{j}_T0_total", s.operating_torque)
    for name, value in sig.items():
        out.setdefault(name, value)
    return out
