"""The compiled closed-loop sample: sensors, controller, m Lawson–RK4 steps, logging.

One sample is one CasADi SX function (see :mod:`compliantctl.verify.simulate` for the
method). With a C compiler it is generated to C together with a small driver loop and
called once per run through ``ctypes`` (no Python per sample); libraries are cached on disk
(``$COMPLIANTCTL_CACHE`` or ``~/.cache/compliantctl/verify``) by a digest of the structure
and of these modules' source. Without a compiler, CasADi's virtual machine evaluates the
same function over chunks of samples (``mapaccum``).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError, SignalNameError
from .dynamics import ParameterPack, output_rows, symbolic_dynamics
from .nonlinear_plant import NonlinearPlant
from .sensors import quantize
from .trajectory import COMPUTED_SUFFIX, MEASURED_PREFIX

__all__ = ["Program", "build_program", "exponentials"]

_CHUNK = 250
#: Up to this many substeps are inlined into one SX graph; more run as a compiled loop.
_INLINE_SUBSTEPS = 4
#: Points per substep of the load average.
_LOAD_POINTS = 16


@dataclass(frozen=True)
class Program:
    """The compiled (or VM) chunk function and what its log rows are."""

    function: Any
    log_names: tuple[str, ...]
    chunk: int
    backend: str
    sample: Any = None


def build_program(plant: NonlinearPlant, controller: Any, substeps: int, meas_names: tuple[str, ...],
                   quanta: np.ndarray, backend: str, dynamics: Any = None) -> tuple[Program, np.ndarray]:
    import casadi as ca
    model = plant.model
    nx, nu, nd = len(plant.state_names), len(model.command_names), len(model.disturbance_names)
    nc, nm, nr = len(controller.states), len(meas_names), len(controller.references)
    pack = ParameterPack()
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    d = ca.SX.sym("d", nd)
    # dynamics: another f with symbolic_dynamics' signature (the full nonlinear legs, see legs_simulation)
    xdot, sig = (dynamics or symbolic_dynamics)(plant, pack, x, u, d)
    # Lawson-RK4 on the remainder g = f - A x - B c, with the linear part exact:
    # x(t+h) = e^{Ah} x + Φ(h) c + ∫ e^{A(t+h-s)} g ds, c = [u; d] held over the step
    a_lin, b_lin = plant.linear_part()
    h = plant.step
    ex_half, ph_half = exponentials(a_lin, b_lin, h / 2)
    _, ph_full = exponentials(a_lin, b_lin, h)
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

    outs = output_rows(plant, x, u, d, sig)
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
            hstep = plant.step
            # started at rest: the implicit impulse on the free velocity (no sliding force was
            # applied): stick, or slide slower by thr; a motor at rest at both ends did not move
            removed0 = ca.fmin(ca.fmax(v1, -thr), thr)
            v_rest = v1 - removed0
            q_rest = ca.if_else(v_rest == 0, x[ci], parts[ci] - 0.5 * hstep * removed0)
            # reversed: the velocity, linear over the step, crossed zero at the fraction
            # theta = v0/(v0 - v1); the motor stopped there (having moved v0 theta h/2), then
            # the rest of the step starts from rest with the implicit impulse over (1 - theta) h
            v0 = x[n + ci]
            theta = v0 / (v0 - v1 + (v0 == v1))
            q_stop = x[ci] + 0.5 * v0 * theta * hstep
            gain = (v1 + s0 * thr - v0) * (1 - theta)  # velocity the other forces add after the stop
            removed1 = ca.fmin(ca.fmax(gain, -thr * (1 - theta)), thr * (1 - theta))
            v_rev = gain - removed1
            q_rev = q_stop + 0.5 * v_rev * (1 - theta) * hstep
            parts[n + ci] = ca.if_else(sliding_on, v1, ca.if_else(s0 == 0, v_rest, v_rev))
            parts[ci] = ca.if_else(sliding_on, parts[ci], ca.if_else(s0 == 0, q_rest, q_rev))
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
        program = Program(runner, log_names, _CHUNK, used, sample)
        _PROGRAMS[(key, backend)] = program
    return program, values


_PROGRAMS: dict[tuple[str, str], Program] = {}


def _engine_source_hash() -> str:
    """Digest of the modules that shape the generated code (a changed engine never reuses a stale library)."""
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for name in ("engine.py", "dynamics.py", "nonlinear_plant.py", "sensors.py"):
        digest.update((here / name).read_bytes())
    return digest.hexdigest()[:16]


def exponentials(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """e^{A τ} and ∫₀^τ e^{A s} ds B from one exponential of [[A, B], [0, 0]] τ (Van Loan)."""
    from scipy.linalg import expm
    n, m = b.shape
    e = expm(np.block([[a, b], [np.zeros((m, n + m))]]) * tau)
    return e[:n, :n], e[:n, n:]


def _cache_dir() -> Path:
    """Where compiled runs are kept: ``$COMPLIANTCTL_CACHE``, else the user cache, else a temp dir."""
    root = os.environ.get("COMPLIANTCTL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "compliantctl")
    user = getattr(os, "getuid", lambda: 0)()
    for path in (Path(root) / "verify", Path(tempfile.gettempdir()) / f"compliantctl-verify-{user}"):
        try:
            path.mkdir(parents=True, exist_ok=True)
            if os.access(path, os.W_OK):
                return path
        except OSError:  # a read-only home (CI): fall through to the temp dir
            continue
    raise ScenarioError("no writable cache directory for the compiled simulation; set COMPLIANTCTL_CACHE "
                        "or use backend='casadi'")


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
