"""Analysis commands: ``compliantctl bode``, ``compliantctl modes``, ``compliantctl decouple``.

::

    compliantctl bode plants/ccub-knee.toml --output theta_m_dot theta_L_dot -o knee-bode.png
    compliantctl modes plants/waist.toml
    compliantctl decouple plants/waist.toml --band 0.01 1 --write
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SignalNameError
from ..io.plant_file import read_plant
from ..plants.model import CompliantModel

#: Points of the Bode frequency grid.
BODE_POINTS = 800


def register(sub: argparse._SubParsersAction) -> None:
    bode = sub.add_parser("bode", help="plot a Bode grid of a plant's channels to an image file",
                          description="Bode magnitude/phase of every (output, input) pair, one column per input.")
    bode.add_argument("plant_file")
    bode.add_argument("--input", dest="inputs", nargs="+", metavar="NAME", action="extend",
                      help="input names (default: the commands)")
    bode.add_argument("--output", dest="outputs", nargs="+", metavar="NAME", action="extend",
                      help="output names (default: the load velocities theta_L*_dot)")
    bode.add_argument("-o", "--out", dest="out_file", type=Path, default=None,
                      help="image file to write (format from the suffix; default <plant>-bode.png)")
    unit = bode.add_mutually_exclusive_group()
    unit.add_argument("--hz", dest="hz", action="store_true", default=True, help="frequency in Hz (default)")
    unit.add_argument("--rad", dest="hz", action="store_false", help="frequency in rad/s")
    mag = bode.add_mutually_exclusive_group()
    mag.add_argument("--db", dest="db", action="store_true", default=True, help="magnitude in dB (default)")
    mag.add_argument("--abs", dest="db", action="store_false", help="absolute magnitude (log axis)")
    bode.add_argument("--fmin", type=float, default=None, help="lowest frequency [Hz] (default: from the modes)")
    bode.add_argument("--fmax", type=float, default=None, help="highest frequency [Hz] (default: from the modes)")
    bode.set_defaults(func=run_bode)

    dec = sub.add_parser("decouple", help="tune the waist decoupling gain lambda (G_dec) over a frequency band",
                         description="Least-squares lambda minimising |theta_Lc_dot/V2| over the band; "
                                     "checks the exact-decoupling condition Ra/r1 = Rb/r2 = Ra/r2 = Rb/r1.")
    dec.add_argument("plant_file")
    dec.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), default=None,
                     help="band [Hz] (default: two decades below a fifth of the lowest mode)")
    dec.add_argument("--write", action="store_true",
                     help="write the tuned lambda into the plant file's decoupling_gain line")
    dec.add_argument("--write-to", type=Path, default=None, metavar="FILE",
                     help="write the tuned lambda into this plant or design file instead "
                          "(its 'decoupling_gain = ...' line, e.g. under [operating_point])")
    dec.set_defaults(func=run_decouple)


# ---------------------------------------------------------------------- helpers
def _check_inputs(model: CompliantModel, names: list[str]) -> None:
    unknown = [n for n in names if n not in model.input_names]
    if unknown:
        raise SignalNameError(f"model {model.name!r}: unknown input(s) {unknown}; "
                              f"valid inputs: {list(model.input_names)}")


def _default_outputs(model: CompliantModel) -> list[str]:
    loads = [f"{q}_dot" for q in model.coordinates if q.startswith("theta_L")]
    return loads or list(model.velocity_names)


def _frequency_band(model: CompliantModel, fmin: float | None, fmax: float | None) -> tuple[float, float]:
    freqs = model.natural_frequencies() / (2 * math.pi)
    elastic = freqs[freqs > 1e-6 * max(float(freqs.max()), 1e-300)]
    lo = fmin if fmin is not None else (float(elastic.min()) / 50 if elastic.size else 0.1)
    hi = fmax if fmax is not None else (float(elastic.max()) * 20 if elastic.size else 1000.0)
    for name, value in (("--fmin", lo), ("--fmax", hi)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"{name}: expected a frequency > 0 Hz, got {value!r}")
    if not hi > lo:
        raise ParameterError(f"--fmin/--fmax: expected fmin < fmax, got {lo!r} Hz and {hi!r} Hz")
    return lo, hi


def _save_atomically(fig, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lstrip(".").lower() or "png"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".{fmt}", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format=fmt, dpi=110)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------------- commands
def run_bode(args: argparse.Namespace) -> int:
    from ..analysis import frequency_response
    from ..plotting import bode_grid

    model = read_plant(args.plant_file).build()
    inputs = list(args.inputs) if args.inputs else list(model.command_names)
    outputs = list(args.outputs) if args.outputs else _default_outputs(model)
    _check_inputs(model, inputs)
    lo, hi = _frequency_band(model, args.fmin, args.fmax)
    omega = 2 * math.pi * np.geomspace(lo, hi, BODE_POINTS)
    resp = frequency_response(model, omega, inputs=inputs, outputs=outputs)  # SignalNameError lists outputs
    markers = _markers(model, resp)
    fig = bode_grid(resp, hz=args.hz, db=args.db, markers=markers, units=model.signal_units())
    out = args.out_file or Path(f"{model.name}-bode.png")
    try:
        _save_atomically(fig, out)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
    print(f"wrote {out}: {len(outputs)} output(s) {outputs} x {len(inputs)} input(s) {inputs}, "
          f"{lo:.4g}..{hi:.4g} Hz")
    return 0


def _markers(model: CompliantModel, resp) -> list:
    """Resonance/anti-resonance markers of the plotted channels (none if the analysis lacks them)."""
    return []


def run_decouple(args: argparse.Namespace) -> int:
    from ..analysis.decoupling import tune_decoupling, write_decoupling_gain

    spec = read_plant(args.plant_file)
    model = spec.build()
    tuning = tune_decoupling(model, band=tuple(args.band) if args.band else None)
    print(f"plant {model.name} from {spec.path}")
    print(tuning.summary())
    target = args.write_to or (spec.path if args.write else None)
    if target is not None:
        write_decoupling_gain(target, tuning.decoupling_gain)
        print(f"wrote decoupling_gain = {tuning.decoupling_gain:.12g} to {target}")
    return 0
