"""Sampled closed-loop simulation: a discrete controller around the nonlinear plant.

At every sample t_k = k T_s the plant outputs are measured (sampled, quantised, noisy), the
controller runs once, and its command is held (zero-order hold) over [t_k, t_k+1) — or over
[t_k+1, t_k+2) with ``controller.delay_steps = 1``. Between samples the plant is integrated
with m fixed steps h = T_s/m of a **Lawson–RK4** exponential integrator (Hochbruck &
Ostermann, "Exponential integrators", Acta Numerica 2010, §2.3): the plant is split into its
tangent linear part ``A x + B [u; d]`` (the linear model, currents included) and the
nonlinear remainder g = f − A x − B [u; d]; the linear part is integrated exactly with the
matrix exponentials e^{Ah/2}, e^{Ah} and ∫e^{As}ds B (computed once per run), the remainder by
the four RK4 stages. With every effect off g = 0 and the scheme *is* the exact ZOH
discretisation, whatever h; with effects on its error is O(h⁴) in the remainder only, so the
fast but linear modes (winding currents, stiff springs) set no step bound.

The step is chosen from the remainder's fastest rate ρ (curve-segment and backlash spring
modes, friction slope, cogging stiffness, back-EMF removed by a current limit): h ≤
``accuracy``/ρ. The friction regularisation is then set for h (see
:mod:`compliantctl.verify.nonlinear_plant`). After the run the step is checked against the
cogging frequency the motor speeds reached: when h·ω_cog > 1 a ``"step_check"`` event says
so and how many substeps would resolve it (the cogging torque is averaged over each step by
default, so it does not alias). The step is fixed within a run: no variable-step solver is restarted at the samples.
An amplifier current limit with winding inductance is a projection of the current state
onto [−i_peak, i_peak] after every step. Commands are held over the sample (ZOH); a load
torque is held over each substep at its mean (16-point midpoint rule), so a short impact
keeps its impulse whatever the step.

Speed: the whole sample (sensors, controller, m integration steps, logging) is one CasADi
SX function; a chunk of samples is its ``mapaccum`` and is compiled to C (gcc, cached on
disk by structure) so the loop runs without Python. Plant values (and the exponentials)
are an input of the compiled code, so parameter sweeps reuse it. Without a C compiler
CasADi's virtual machine evaluates the same function.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError, SignalNameError
from ..plants.model import CompliantModel
from .nonlinear_plant import NonlinearPlant, ParameterPack, nonlinear_plant, symbolic_dynamics
from .scenario import NonlinearOptions, Scenario
from .sensors import draw_noise, quantize, sensor_model
from .trajectory import COMPUTED_SUFFIX, MEASURED_PREFIX, Event, Trajectory

__all__ = ["simulate", "choose_substeps", "BACKENDS", "DEFAULT_ACCURACY"]

BACKENDS = ("auto", "compiled", "casadi")
#: ρ h bound of the default step: RK4's local error (ρh)⁵/120 ≈ 1e-7 per step on the fastest mode.
DEFAULT_ACCURACY = 0.1
_CHUNK = 250
#: Up to this many substeps are inlined into one SX graph; more run as a compiled loop.
_INLINE_SUBSTEPS = 4
#: Points per substep of the load average.
_LOAD_POINTS = 16


# ---------------------------------------------------------------------- step choice
def choose_substeps(model: CompliantModel, options: NonlinearOptions, sample_time: float, *,
                    accuracy: float = DEFAULT_ACCURACY) -> int:
    """Number m of integration steps per sample so that ρ h ≤ ``accuracy`` (h = T_s/m).

    ρ is the largest rate of the nonlinear remainder
    (:meth:`~compliantctl.verify.nonlinear_plant.NonlinearPlant.remainder_rate`); the linear
    part is integrated exactly and sets no bound. Friction: ``tanh`` with the automatic
    friction velocity derives v_s from h (h F_c/(J_m v_s) = 1/2), a given v_s adds its rate
    F_c/(J_m v_s); ``stick_slip`` with a given ``friction_velocity`` v keeps the velocity
    quantum of one friction impulse h F_c/J_m ≤ v (breakaway and stops timed to that
    resolution; the error of the default, unbounded step is reported by the benchmark).
    """
    plant = nonlinear_plant(model, options, step=sample_time)
    rho = plant.remainder_rate(friction=options.friction_velocity > 0)  # tanh model only
    m = max(1, int(math.ceil(sample_time * rho / accuracy - 1e-9)))
    if options.friction and options.friction_model == "stick_slip" and options.friction_velocity > 0:
        # the stick-slip impulse changes a velocity by at most h F_c / J_m per step: keep that
        # quantum below the requested friction velocity (it sets how well breakaway is timed)
        for d in plant.drives:
            if d.coulomb_torque > 0:
                quantum = sample_time * d.coulomb_torque * plant.inertia_inv[d.coordinate, d.coordinate]
                m = max(m, int(math.ceil(quantum / options.friction_velocity - 1e-9)))
    return m


# ---------------------------------------------------------------------- symbolic sample
@dataclass(frozen=True)
class _Program:
    """The compiled (or VM) chunk function and what its log rows are."""

    function: Any
    log_names: tuple[str, ...]
    chunk: int
    backend: str
    sample: Any = None


def _output_rows(plant: NonlinearPlant, x, u, d, sig: dict) -> dict:
    """Every model output (nonlinear where the plant is) plus the plant's extra signals."""
    import casadi as ca
    model = plant.model
    out: dict[str, Any] = {}
    nxm = len(model.state_names)
    uu = ca.vertcat(u, d)
    for name, s in model.signals().items():
        if name in sig:
            out[name] = sig[name]
        elif name in plant.state_names:
            out[name] = x[plant.state_names.index(name)]
        else:
            c = ca.DM(np.asarray(s.c, dtype=float).reshape(1, -1))
            dd = ca.DM(np.asarray(s.d, dtype=float).reshape(1, -1))
            out[name] = ca.mtimes(c, x[:nxm]) + (ca.mtimes(dd, uu) if uu.numel() else 0)
    for s in plant.springs:
        out[f"{s.output_name}_total"] = sig[s.output_name] + s.operating_torque
    for name, value in sig.items():
        out.setdefault(name, value)
    return out


def _build_program(plant: NonlinearPlant, controller: Any, substeps: int, meas_names: tuple[str, ...],
                   quanta: np.ndarray, backend: str) -> tuple[_Program, np.ndarray]:
    import casadi as ca
    model = plant.model
    nx, nu, nd = len(plant.state_names), len(model.command_names), len(model.disturbance_names)
    nc, nm, nr = len(controller.states), len(meas_names), len(controller.references)
    pack = ParameterPack()
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    d = ca.SX.sym("d", nd)
    xdot, sig = symbolic_dynamics(plant, pack, x, u, d)
    # Lawson-RK4 on the remainder g = f - A x - B c, with the linear part exact:
    # x(t+h) = e^{Ah} x + Φ(h) c + ∫ e^{A(t+h-s)} g ds, c = [u; d] held over the step
    a_lin, b_lin = plant.linear_part()
    h = plant.step
    ex_half, ph_half = _exponentials(a_lin, b_lin, h / 2)
    _, ph_full = _exponentials(a_lin, b_lin, h)
    am, bm = pack.matrix("A_lin", a_lin), pack.matrix("B_lin", b_lin)
    eh = pack.matrix("exp_half", ex_half)
    p1, p2 = pack.matrix("phi_half", ph_half), pack.matrix("phi_full", ph_full)
    p_sym = pack.vector()
    c = ca.vertcat(u, d)
    n = model.n_coordinates
    # position rows: q' = v in f and in A (B has none), so their remainder is an exact zero;
    # writing it so keeps the structural zeros and halves the exponential products
    rest = xdot[n:] - ca.mtimes(am[n:, :], x) - ca.mtimes(bm[n:, :], c)
    g = ca.Function("g", [x, u, d, p_sym], [ca.vertcat(ca.SX(n, 1), rest)])
    # stick-slip friction (see nonlinear_plant): while a motor slides, its Coulomb force
    # -F_c sign(v0) is constant over the step and goes into the RK4 part (4th order); when it
    # starts at rest or reverses, the step is corrected by the implicit impulse below
    sticking = [j for j, dr in enumerate(plant.drives)
                if dr.coulomb_torque > 0 and plant.options.friction_model == "stick_slip"]
    slide = ca.SX(nx, 1)
    for j in sticking:
        ci = plant.drives[j].coordinate
        col = pack.matrix(f"drive{j}_jinv_col", plant.inertia_inv[:, ci].reshape(-1, 1))
        force = -pack.scalar(f"drive{j}_Fc_slide", plant.drives[j].coulomb_torque) * ca.sign(x[n + ci])
        slide = slide + ca.vertcat(ca.SX(n, 1), col * force, ca.SX(nx - 2 * n, 1))

    def stage(xx):
        return g(xx, u, d, p_sym) + slide

    g1 = stage(x)
    ex0 = ca.mtimes(eh, x)
    eg1 = ca.mtimes(eh, g1)
    forced_half = ca.mtimes(p1, c)
    g2 = stage(ex0 + forced_half + h / 2 * eg1)
    g3 = stage(ex0 + forced_half + h / 2 * g2)
    forced_full = ca.mtimes(p2, c)
    g4 = stage(ca.mtimes(eh, ex0 + h * g3) + forced_full)
    x_next = ca.mtimes(eh, ex0 + h / 6 * eg1 + h / 3 * (g2 + g3)) + forced_full + h / 6 * g4

    outs = _output_rows(plant, x, u, d, sig)
    missing = [m for m in meas_names if m not in outs]
    if missing:
        raise SignalNameError(f"controller measures {missing}, which plant {model.name!r} does not output; "
                              f"outputs: {sorted(outs)}")
    # sample function
    xs = ca.SX.sym("xs", nx)
    xc = ca.SX.sym("xc", nc)
    up = ca.SX.sym("up", nu)
    r = ca.SX.sym("r", nr)
    w = ca.SX.sym("w", nm)
    dseq = ca.SX.sym("dseq", nd * substeps)
    out_names = tuple(outs)
    out_fn = ca.Function("outputs", [x, u, d, p_sym], [ca.vertcat(*[outs[k] for k in out_names])])
    y_fn = ca.Function("measured", [x, u, d, p_sym], [ca.vertcat(*[outs[k] for k in meas_names])])
    a_c = pack.matrix("ctrl_A", controller.A)
    b_c = pack.matrix("ctrl_B", controller.B)
    c_c = pack.matrix("ctrl_C", controller.C)
    d_c = pack.matrix("ctrl_D", controller.D)
    pack.flag("quanta", tuple(quanta > 0))
    qv = pack.matrix("quanta", quanta.reshape(-1, 1)) if nm else ca.SX(0, 1)
    pack.flag("delay", int(controller.delay_steps))
    d0 = dseq[:nd]
    y = y_fn(xs, up, d0, p_sym) + w
    meas = ca.vertcat(*[quantize(y[i], qv[i], ca.floor) if quanta[i] > 0 else y[i] for i in range(nm)]) \
        if nm else ca.SX(0, 1)
    v = ca.vertcat(meas, r)
    u_new = ca.mtimes(c_c, xc) + ca.mtimes(d_c, v)
    xc_next = ca.mtimes(a_c, xc) + ca.mtimes(b_c, v)
    ua = up if controller.delay_steps else u_new
    limited = [j for j, dr in enumerate(plant.drives) if plant.has_currents and math.isfinite(dr.peak_current)]
    ipk = [pack.scalar(f"drive{j}_ipeak_projection", plant.drives[j].peak_current) for j in limited]
    # velocity change one step of Coulomb friction can make: h F_c (J^-1)_mm
    dv = [pack.scalar(f"drive{j}_friction_impulse",
                      plant.step * plant.drives[j].coulomb_torque * plant.inertia_inv[plant.drives[j].coordinate,
                                                                                       plant.drives[j].coordinate])
          for j in sticking]
    p_all = pack.vector()
    x_proj = x_next
    if limited or sticking:
        parts = [x_proj[i] for i in range(nx)]
        for jj, lim in zip(limited, ipk):  # projection onto the current limit (see nonlinear_plant)
            parts[2 * n + jj] = ca.fmin(ca.fmax(parts[2 * n + jj], -lim), lim)
        for jj, thr in zip(sticking, dv):
            ci = plant.drives[jj].coordinate
            s0, v1 = ca.sign(x[n + ci]), parts[n + ci]
            sliding_on = ca.logic_and(s0 != 0, ca.sign(v1) == s0)
            # otherwise: undo the sliding force (its velocity and position effect over the step),
            # then the implicit impulse: stick, or slide slower by thr
            v_free = v1 + s0 * thr
            removed = ca.fmin(ca.fmax(v_free, -thr), thr)
            v_new = v_free - removed
            # a constant force over the step moves the position by h/2 of its velocity change;
            # a motor at rest at both ends of the step did not move at all
            q_new = ca.if_else(ca.logic_and(s0 == 0, v_new == 0), x[ci],
                               parts[ci] + 0.5 * plant.step * (s0 * thr - removed))
            parts[n + ci] = ca.if_else(sliding_on, v1, v_new)
            parts[ci] = ca.if_else(sliding_on, parts[ci], q_new)
        x_proj = ca.vertcat(*parts)
    sub = ca.Function("substep", [x, u, d, p_all], [x_proj])
    log_names = (plant.state_names + tuple(model.command_names) + out_names
                 + tuple(MEASURED_PREFIX + m for m in meas_names)
                 + tuple(c + COMPUTED_SUFFIX for c in model.command_names))
    if substeps <= _INLINE_SUBSTEPS:  # one flat SX graph: fastest to run, small enough to compile
        xk = xs
        for j in range(substeps):
            xk = sub(xk, ua, dseq[j * nd:(j + 1) * nd], p_all)
        log = ca.vertcat(xs, ua, out_fn(xs, ua, d0, p_sym), meas, u_new)
        sample = ca.Function("sample", [xs, xc, up, p_all, r, w, dseq],
                             [ca.densify(o) for o in (xk, xc_next, u_new, log)])
    else:  # the substeps as a compiled loop (fold), so code size does not grow with m
        pre = ca.Function("pre", [xs, xc, up, p_all, r, w, dseq],
                          [xc_next, u_new, ua, ca.vertcat(xs, ua, out_fn(xs, ua, d0, p_sym), meas, u_new)])
        loop = sub.fold(substeps)
        mx = [ca.MX.sym(nm_, sh.shape[0]) for nm_, sh in (("xs", xs), ("xc", xc), ("up", up), ("p", p_all),
                                                        ("r", r), ("w", w), ("dseq", dseq))]
        xc_n, u_n, ua_n, log = pre(*mx)
        xk = loop(mx[0], ua_n, ca.reshape(mx[6], nd, substeps), mx[3])
        sample = ca.Function("sample", mx, [ca.densify(o) for o in (xk, xc_n, u_n, log)])
    values = pack.numeric()
    key = hashlib.sha256(repr((pack.signature, substeps, nm, nr, nc, nx, nu, nd, out_names, meas_names,
                               ca.__version__, _CHUNK, _engine_source_hash())).encode()).hexdigest()[:20]
    program = _PROGRAMS.get((key, backend))
    if program is None:
        runner, used = _compile(sample, key, backend)
        program = _Program(runner, log_names, _CHUNK, used, sample)
        _PROGRAMS[(key, backend)] = program
    return program, values


_PROGRAMS: dict[tuple[str, str], _Program] = {}


def _engine_source_hash() -> str:
    """Digest of the modules that shape the generated code (a changed engine never reuses a stale library)."""
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in ("simulate.py", "nonlinear_plant.py", "sensors.py"):
        digest.update((here / name).read_bytes())
    return digest.hexdigest()[:16]


def _exponentials(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """e^{A τ} and ∫₀^τ e^{A s} ds B from one exponential of [[A, B], [0, 0]] τ (Van Loan)."""
    from scipy.linalg import expm
    n, m = b.shape
    e = expm(np.block([[a, b], [np.zeros((m, n + m))]]) * tau)
    return e[:n, :n], e[:n, n:]


def _cache_dir() -> Path:
    root = os.environ.get("COMPLIANTCTL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "compliantctl")
    path = Path(root) / "verify"
    path.mkdir(parents=True, exist_ok=True)
    return path


_DRIVER = r"""
/* compliantctl driver: the whole run in C, one call from Python (no per-sample overhead). */
#include <math.h>
int compliantctl_run(long long n, const double* x0, const double* xc0, const double* up0,
                     const double* p, const double* r, const double* w, const double* d, double* log) {
  double x[NX + 1], xc[NC + 1], up[NU + 1], xn[NX + 1], xcn[NC + 1], un[NU + 1];
  const casadi_real* arg[SZ_ARG + 1]; casadi_real* res[SZ_RES + 1];
  casadi_int iw[SZ_IW + 1]; casadi_real wk[SZ_W + 1];
  long long k; int i;
  for (i = 0; i < NX; ++i) x[i] = x0[i];
  for (i = 0; i < NC; ++i) xc[i] = xc0[i];
  for (i = 0; i < NU; ++i) up[i] = up0[i];
  for (k = 0; k < n; ++k) {
    arg[0] = x; arg[1] = xc; arg[2] = up; arg[3] = p;
    arg[4] = r + k * NR; arg[5] = w + k * NM; arg[6] = d + k * ND;
    res[0] = xn; res[1] = xcn; res[2] = un; res[3] = log + k * NLOG;
    if (sample(arg, res, iw, wk, 0)) return -1;
    for (i = 0; i < NX; ++i) { x[i] = xn[i]; if (!isfinite(xn[i])) return (int)(k + 1); }
    for (i = 0; i < NC; ++i) xc[i] = xcn[i];
    for (i = 0; i < NU; ++i) up[i] = un[i];
  }
  return (int)n;
}
"""


class _CompiledRun:
    """The compiled run: ``run(x0, xc0, up0, p, r, w, d)`` → (log (N, nlog), samples done)."""

    def __init__(self, lib_path: Path, sizes: dict[str, int]) -> None:
        import ctypes
        self._lib = ctypes.CDLL(str(lib_path), mode=os.RTLD_LOCAL)
        self._fn = self._lib.compliantctl_run
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_longlong] + [ctypes.c_void_p] * 8
        self.sizes = sizes

    def __call__(self, x0, xc0, up0, p, r, w, d) -> tuple[np.ndarray, int]:
        n = r.shape[0]
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (x0, xc0, up0, p, r, w, d)]
        # one dummy element keeps every pointer valid for zero-size inputs
        arrays = [a if a.size else np.zeros(1) for a in arrays]
        log = np.zeros((n, self.sizes["NLOG"]))
        done = self._fn(n, *[a.ctypes.data for a in arrays], log.ctypes.data)
        if done < 0:
            raise RuntimeError("compiled simulation step reported an error")
        return log, int(done)


def _compile(sample: Any, key: str, backend: str) -> tuple[Any, str]:
    """The run compiled to C with a driver loop (cached by ``key``), or the CasADi VM chunk."""
    import casadi as ca
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if backend == "casadi" or (backend == "auto" and compiler is None):
        return sample.mapaccum("chunk", _CHUNK, 3), "casadi"
    if compiler is None:
        raise ScenarioError("simulate(backend='compiled') needs a C compiler (gcc or $CC); "
                            "use backend='casadi' or 'auto'")
    sizes = {"NX": sample.nnz_in(0), "NC": sample.nnz_in(1), "NU": sample.nnz_in(2), "NR": sample.nnz_in(4),
             "NM": sample.nnz_in(5), "ND": sample.nnz_in(6), "NLOG": sample.nnz_out(3),
             "SZ_ARG": sample.sz_arg(), "SZ_RES": sample.sz_res(), "SZ_IW": sample.sz_iw(), "SZ_W": sample.sz_w()}
    lib = _cache_dir() / f"run_{key}.so"
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            cg = ca.CodeGenerator(f"run_{key}.c", {"with_header": False})
            cg.add(sample)
            cg.generate(tmp + os.sep)
            src = Path(tmp) / f"run_{key}.c"
            defines = "".join(f"#define {k} {v}\n" for k, v in sizes.items())
            src.write_text(src.read_text() + "\n" + defines + _DRIVER)
            out = Path(tmp) / lib.name
            # -Bsymbolic: the driver calls this library's own step even when another run's library
            # (same symbol names) is loaded in the process
            cmd = [compiler, "-O2", "-fPIC", "-shared", "-Wl,-Bsymbolic", str(src), "-o", str(out), "-lm"]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                if backend == "compiled":
                    raise ScenarioError(f"compiling the simulation step failed: {res.stderr[-800:]}")
                return sample.mapaccum("chunk", _CHUNK, 3), "casadi"
            os.replace(out, lib)  # atomic: a concurrent run sees the whole library or none
    return _CompiledRun(lib, sizes), "compiled"


# ---------------------------------------------------------------------- run
def _initial_state(plant: NonlinearPlant, scenario: Scenario) -> np.ndarray:
    x0 = np.zeros(len(plant.state_names))
    for name, value in scenario.initial_offsets.items():
        if name not in plant.state_names:
            raise ScenarioError(f"scenario {scenario.name!r}: initial offset of {name!r}, which is not a state of "
                                f"plant {plant.model.name!r}; states: {list(plant.state_names)}")
        x0[plant.state_names.index(name)] = value
    return x0


def _apply_changes(model: CompliantModel, scenario: Scenario) -> CompliantModel:
    if not scenario.parameter_changes:
        return model
    try:
        return model.rebuilt(**dict(scenario.parameter_changes))
    except ValueError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: parameter changes {dict(scenario.parameter_changes)} "
                            f"cannot be applied to plant {model.name!r}: {exc}") from None


def _intervals(t: np.ndarray, flag: np.ndarray, ts: float) -> list[tuple[float, float]]:
    on = np.asarray(flag) > 0.5
    if not on.any():
        return []
    edges = np.diff(np.concatenate(([0], on.astype(int), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [(float(t[s]), float((e - s) * ts)) for s, e in zip(starts, ends)]


def _events(plant: NonlinearPlant, tr: dict, t: np.ndarray, ts: float) -> list[Event]:
    events: list[Event] = []
    for dr in plant.drives:
        for kind, key in (("voltage_saturation", f"sat_voltage_{dr.name}"), ("current_limit", f"sat_current_{dr.name}")):
            if key in tr:
                for start, dur in _intervals(t, tr[key], ts):
                    events.append(Event(start, kind, dr.name, dur, f"{kind.replace('_', ' ')} of drive "
                                                                   f"{dr.name!r} for {dur:.4g} s"))
        if dr.cogging_amplitude != 0:
            speed = np.abs(tr[plant.model.coordinates[dr.coordinate] + "_dot"])
            worst = float(np.max(speed) * abs(dr.cogging_wavenumber) * plant.step) if speed.size else 0.0
            if worst > 1.0:
                k = int(np.argmax(speed))
                how = ("its torque was averaged over each step (cogging_average)" if plant.options.cogging_average
                       else "the sampled cogging torque aliases")
                events.append(Event(float(t[k]), "step_check", dr.name, 0.0,
                                    f"integration step {plant.step:.3g} s does not resolve the cogging of drive "
                                    f"{dr.name!r} at {speed[k]:.3g} rad/s (h*omega_cog = {worst:.2f} > 1): {how}; "
                                    f"substeps={int(math.ceil(worst * round(ts / plant.step)))} would resolve it"))
    return sorted(events, key=lambda e: e.time)


def simulate(plant: CompliantModel, controller: Any, scenario: Scenario, *, substeps: int | None = None,
             accuracy: float = DEFAULT_ACCURACY, backend: str = "auto") -> Trajectory:
    """Run ``controller`` around the nonlinear ``plant`` through ``scenario``.

    Parameters
    ----------
    plant : CompliantModel
        The linear model; the scenario's parameter changes and nonlinearities are applied to it.
    controller : DiscreteController
        Runs at its ``Ts``; inputs are measurement names (plant outputs) then ``ref_<output>``;
        outputs the plant's commands; ``delay_steps`` applied here.
    scenario : Scenario
        Duration, references, loads, offsets, options, seed.
    substeps : int, optional
        Integration steps per sample (default: :func:`choose_substeps`).
    accuracy : float, optional
        ρ h bound of the default step.
    backend : {"auto", "compiled", "casadi"}
        ``compiled``: C code by gcc (cached); ``casadi``: CasADi's VM; ``auto``: compiled when a
        compiler exists.

    Returns
    -------
    Trajectory
        Samples t_k = k T_s, k = 0..round(duration/T_s).
    """
    if backend not in BACKENDS:
        raise ScenarioError(f"simulate backend: expected one of {BACKENDS}, got {backend!r}")
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"simulate: scenario must be a compliantctl.verify.Scenario, got {type(scenario).__name__}"
                            " (convert a file scenario with Scenario.from_definition)")
    wall0 = _time.perf_counter()
    model = _apply_changes(plant, scenario)
    if tuple(controller.outputs) != tuple(model.command_names):
        raise SignalNameError(f"controller outputs {list(controller.outputs)} are not the commands of plant "
                              f"{model.name!r} {list(model.command_names)}")
    options = scenario.nonlinearities
    ts = float(controller.Ts)
    if substeps:
        m = int(substeps)
    else:
        skey = _fingerprint(model, options, ts, accuracy)
        m = _SUBSTEPS.get(skey) or _SUBSTEPS.setdefault(skey, choose_substeps(model, options, ts, accuracy=accuracy))
    if m < 1:
        raise ScenarioError(f"simulate: substeps must be >= 1, got {substeps!r}")
    tr = _run(model, controller, scenario, m, backend)
    info = dict(tr.info, wall_time=_time.perf_counter() - wall0)
    return Trajectory(**{**{f: getattr(tr, f) for f in tr.__dataclass_fields__}, "info": info})


def _fingerprint(*objs: Any) -> str:
    """Digest of models, controllers, options and arrays (what a prepared run depends on)."""
    digest = hashlib.sha256()

    def feed(o: Any) -> None:
        if isinstance(o, np.ndarray):
            digest.update(str(o.shape).encode())
            digest.update(np.ascontiguousarray(o, dtype=float).tobytes())
        elif isinstance(o, CompliantModel):
            for arr in (o.inertia, o.damping, o.stiffness, o.command_map, o.disturbance_matrix):
                feed(arr)
            for sp in o.springs:  # field by field: numpy's repr of the coefficients is slow
                feed(sp.coefficients)
                digest.update(repr((sp.name, sp.stiffness, sp.damping, sp.linear, sp.curve, sp.backlash)).encode())
            for sig in o.extra_signals:
                feed(np.asarray(sig.c))
                feed(np.asarray(sig.d))
            digest.update(repr((o.name, o.coordinates, o.command_names, o.disturbance_names, o.electrical,
                                o.drives, o.drive_coordinates)).encode())
        elif hasattr(o, "A") and hasattr(o, "Ts") and hasattr(o, "inputs"):  # a DiscreteController
            for arr in (o.A, o.B, o.C, o.D):
                feed(arr)
            digest.update(repr((o.Ts, o.inputs, o.outputs, o.states, o.delay_steps)).encode())
        else:
            digest.update(repr(o).encode())

    for o in objs:
        feed(o)
    return digest.hexdigest()


#: Prepared runs (nonlinear plant, program, parameter values) by fingerprint; bounded.
_PREPARED: dict[str, tuple[Any, Any, np.ndarray]] = {}
_SUBSTEPS: dict[str, int] = {}


def _run(model: CompliantModel, controller: Any, scenario: Scenario, m: int, backend: str) -> Trajectory:
    wall0 = _time.perf_counter()
    options = scenario.nonlinearities
    ts = float(controller.Ts)
    meas_names = tuple(controller.measurements)
    key = _fingerprint(model, controller, options, m, scenario.sensors, backend)
    prepared = _PREPARED.get(key)
    if prepared is None:
        sensors = sensor_model(model, meas_names, scenario.sensors)
        nl = nonlinear_plant(model, options, step=ts / m)
        program, values = _build_program(nl, controller, m, meas_names, sensors.quanta, backend)
        if len(_PREPARED) > 256:
            _PREPARED.clear()
        _PREPARED[key] = prepared = (nl, program, values, sensors)
    nl, program, values, sensors = prepared
    refs = tuple(controller.references)
    unknown = sorted(set(scenario.references) - set(refs))
    if unknown:
        raise ScenarioError(f"scenario {scenario.name!r}: references {unknown} are not tracked by the controller; "
                            f"it tracks {list(refs)}")
    unknown = sorted(set(scenario.disturbances) - set(model.disturbance_names))
    if unknown:
        raise ScenarioError(f"scenario {scenario.name!r}: disturbances {unknown} are not inputs of plant "
                            f"{model.name!r}; disturbances: {list(model.disturbance_names)}")

    n_samples = int(round(scenario.duration / ts)) + 1
    t = np.arange(n_samples) * ts
    chunk = program.chunk if program.backend == "casadi" else n_samples
    n_pad = -(-n_samples // chunk) * chunk
    tp = np.arange(n_pad) * ts
    r_seq = np.array([scenario.reference(name, tp) for name in refs]).reshape(len(refs), n_pad)
    noise = draw_noise(sensors, n_pad, scenario.noise_seed).T
    nd = len(model.disturbance_names)
    # each substep holds the MEAN load over it (midpoint rule on _LOAD_POINTS points): a pulse edge
    # inside a substep then shifts the applied impulse by at most h/(2 _LOAD_POINTS), not h
    offsets = (np.arange(m)[:, None] + (np.arange(_LOAD_POINTS)[None, :] + 0.5) / _LOAD_POINTS) * (ts / m)
    tsub = (tp[:, None] + offsets.ravel()[None, :]).ravel()
    d_all = np.array([scenario.disturbance(name, tsub) for name in model.disturbance_names]).reshape(
        nd, n_pad, m, _LOAD_POINTS).mean(axis=3)
    # rows substep-major: [d(t_k); d(t_k + h); ...], each of length nd
    d_seq = np.concatenate([d_all[:, :, j] for j in range(m)], axis=0) if nd else np.zeros((0, n_pad))
    x = _initial_state(nl, scenario)
    xc = np.zeros(len(controller.states))
    up = np.zeros(len(model.command_names))
    if program.backend == "compiled":
        log, done = program.function(x, xc, up, values, r_seq.T, noise.T, d_seq.T)
        log = log.T[:, :done]
    else:
        logs = []
        for c0 in range(0, n_pad, chunk):
            sl = slice(c0, c0 + chunk)
            xs, xcs, ups, log = program.function(x, xc, up, values, r_seq[:, sl], noise[:, sl], d_seq[:, sl])
            x, xc, up = (np.asarray(a)[:, -1] for a in (xs, xcs, ups))
            logs.append(np.asarray(log))
            if not np.all(np.isfinite(x)):
                break
        log = np.concatenate(logs, axis=1)
    if log.shape[1] < n_samples:  # diverged: pad with NaN so the metrics see it
        log = np.concatenate([log, np.full((log.shape[0], n_samples - log.shape[1]), np.nan)], axis=1)
    log = log[:, :n_samples].T
    names = program.log_names
    idx = {nm: i for i, nm in enumerate(names)}
    nx = len(nl.state_names)
    states = log[:, :nx]
    commands = log[:, nx:nx + len(model.command_names)]
    dist = np.array([scenario.disturbance(nm, t) for nm in model.disturbance_names]).reshape(nd, n_samples).T
    out_names = [nm for nm in names[nx + len(model.command_names):] if nm not in nl.state_names]
    out_cols = [idx[nm] for nm in out_names]
    outputs = np.hstack([log[:, out_cols], r_seq[:, :n_samples].T])
    out_names += ["ref_" + r for r in refs]
    by_name = {nm: log[:, i] for nm, i in idx.items()}
    events = _events(nl, by_name, t, ts)
    info = {"substeps": m, "backend": program.backend, "wall_time": _time.perf_counter() - wall0,
            "electrical": nl.electrical, "scenario": scenario.name, "friction_model": options.friction_model,
            "friction_velocity": {d.name: d.friction_velocity for d in nl.drives
                                  if d.coulomb_torque > 0 and options.friction_model == "tanh"},
            "delay_steps": int(controller.delay_steps)}
    return Trajectory(time=t, state_names=nl.state_names, states=states,
                      input_names=tuple(model.command_names) + tuple(model.disturbance_names),
                      inputs=np.hstack([commands, dist]), output_names=tuple(out_names), outputs=outputs,
                      events=tuple(events), sample_time=ts, step=ts / m, plant_name=model.name,
                      command_names=tuple(model.command_names), operating_torques=nl.operating_torques(),
                      info=info)
