"""``compliantctl design DESIGN_FILE [-o PATH] [--format json|npz|mat|yaml] [--plots DIR]``.

Reads the design file, designs the controller (:func:`compliantctl.designer.design`),
writes the gain file atomically and prints a summary: closed-loop poles summarised (dominant,
slowest, fastest, least damped, ringing, deadbeat count; the full list is in the gain file),
margins at each command, tracking bandwidth against the plant's resonances. ``--plots DIR``
writes the closed-loop figures of ``compliantctl analyze --plots`` for the gain file written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..designer import DesignResult, design
from ..errors import DesignError, GainFileError
from ..io.design_file import GAIN_FORMATS, read_design
from ..io.gain_file import format_from_path, write_gains
from ..io.gain_plant import plant_from_gains
from ..synthesis import analyze_loop
from ..synthesis.pole_summary import summarize_poles
from .analyze_cmd import PLOTS, write_loop_plots
from .display import deg_text, gain_text, hz_text
from .gains_cmd import trim_lines

__all__ = ["register", "run", "summary_lines"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``design`` command to the command line.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers action of the ``compliantctl`` parser
        (:func:`compliantctl.cli.main.build_parser`); the command's parser sets ``func`` to
        :func:`run`.
    """
    p = sub.add_parser("design", help="design a discrete controller from a design file and write its gain file")
    p.add_argument("design_file", help="TOML design file (see designs/)")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="gain file to write (default: [output] path of the design file)")
    p.add_argument("--format", choices=GAIN_FORMATS, default=None,
                   help="gain file encoding (default: from the output suffix, else the design file's [output] format)")
    p.add_argument("--plots", type=Path, default=None, metavar="DIR",
                   help="write the closed-loop figures of `compliantctl analyze --plots` (" + ", ".join(PLOTS)
                        + ") of the gain file written into DIR (replaced as a whole)")
    p.set_defaults(func=run)


def summary_lines(result: DesignResult, path: Path, fmt: str) -> list[str]:
    """The text summary ``compliantctl design`` prints, one string per line.

    The design (plant, sample time, delay, regulator, observer, signals), the trim
    (:func:`compliantctl.cli.gains_cmd.trim_lines`), the closed-loop pole summary, warnings, the
    margins at each command, the weakest controllable and observable modes, the plant's
    resonances against the tracking bandwidths, and the file written.

    Parameters
    ----------
    result : DesignResult
        The design (:func:`compliantctl.designer.design`).
    path : Path
        The gain file written (named in the last line).
    fmt : str
        Its encoding (``"json"``, ``"npz"``, ``"mat"`` or ``"yaml"``).

    Returns
    -------
    list of str
        The lines, without newlines; frequencies printed in Hz, the sample time in ms.
    """
    spec, rep, c = result.spec, result.report, result.controller
    chk = rep.checks
    out = [f"design {spec.name} on plant {spec.model.name} ({spec.plant.path})",
           f"  Ts = {spec.sample_time * 1e3:g} ms, delay {spec.delay_steps} sample(s), {spec.discretization}, "
           f"regulator {spec.regulator.method}, observer {spec.observer.type} ({c.form} form)",
           f"  sensors: {', '.join(spec.sensors)}; references: {', '.join(spec.references) or '-'}; "
           f"commands: {', '.join(c.outputs)}",
           f"  controller: {len(c.states)} states, {len(c.inputs)} inputs, {len(c.outputs)} outputs"]
    if spec.changed_parameters:
        out.append("  operating point: " + ", ".join(f"{k} = {v:.6g}" for k, v in spec.changed_parameters.items()))
    out += trim_lines(result.gains)
    out += [""] + summarize_poles(chk.poles, chk.Ts).lines()
    out += [f"  warning: {w}" for w in chk.warnings]
    out += ["", "margins (loop broken at each command, others closed):"]
    for m in chk.margins:
        out.append(f"  {m.actuator}: gain margin {gain_text(m.gain_margin)} at {hz_text(m.phase_crossover, 3)}, "
                   f"phase margin {deg_text(m.phase_margin)} at {hz_text(m.gain_crossover, 3)}, "
                   f"disk margin {m.disk_margin:.3g}, modulus margin {m.modulus_margin:.3g}")
    w = chk.controllability
    out.append(f"  weakest controllable mode z = {w.eigenvalue:.6g} (PBH {w.measure:.2g}): {', '.join(w.states)}")
    if chk.observability is not None:
        o = chk.observability
        out.append(f"  weakest observable mode z = {o.eigenvalue:.6g} (PBH {o.measure:.2g}): {', '.join(o.states)}")
    res = ", ".join(f"{w / (2 * math.pi):.4g} Hz" for w in rep.resonances) or "none (rigid)"
    out += ["", f"plant resonances (undamped): {res}; Nyquist {rep.nyquist / (2 * math.pi):.4g} Hz"]
    guide = rep.bandwidth_guide
    if guide is not None:
        where = f" in {guide.channel[0]}/{guide.channel[1]}" if guide.channel else ""
        out.append(f"  lowest load resonance{where}: {guide.load_resonance_hz:.4g} Hz; simple controllers reach "
                   f"about {guide.achievable_bandwidth_hz:.4g} Hz (AMARSi D2.2)")
    for ref, bw in rep.bandwidth.items():
        ratio = ""
        if guide is not None and math.isfinite(bw):
            ratio = f" = {bw / (2 * math.pi * guide.load_resonance_hz):.2f} x the lowest load resonance"
        elif rep.resonances.size and math.isfinite(bw):
            ratio = f" = {bw / float(np.min(rep.resonances)):.2f} x the lowest natural frequency"
        out.append(f"  tracking bandwidth ref_{ref} -> {ref} (-3 dB): {hz_text(bw, 3)}{ratio}")
    out += ["", f"wrote {path} ({fmt})"]
    return out


def run(args: argparse.Namespace) -> int:
    """Design the controller of a design file and write its gain file (``compliantctl design``).

    Reads the design file (:func:`compliantctl.io.design_file.read_design`), designs
    (:func:`compliantctl.designer.design`), writes the gain file atomically
    (:func:`compliantctl.io.gain_file.write_gains`) and prints :func:`summary_lines`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``design_file``; ``output`` (Path or None: the design file's
        ``[output] path``); ``format`` (str or None: ``--format``, else from the suffix of
        ``--output``, else the design file's ``[output] format``); ``plots`` (Path or None:
        the directory for the closed-loop figures of ``compliantctl analyze --plots``, made from
        the gain file written, on the plant it records).

    Returns
    -------
    int
        0 when the gain file is written. Bad input (a bad design file, no output path, a design
        that cannot be made, a file the system refuses to write) raises a
        :class:`~compliantctl.errors.CompliantCtlError`, which
        :func:`compliantctl.cli.main.main` answers with exit 2.
    """
    spec = read_design(args.design_file)
    path = args.output if args.output is not None else spec.output_path
    if path is None:
        raise DesignError(f"{spec.path}: no gain file path: give -o PATH or [output] path in the design file")
    if args.format is not None:
        fmt = args.format
    elif args.output is not None:
        fmt = format_from_path(path, spec.output_format)
    else:
        fmt = spec.output_format
    result = design(spec)
    try:
        written = write_gains(result.gains, path, fmt)
    except OSError as exc:  # a file-system refusal is bad input too: no traceback, exit 2
        raise GainFileError(f"{path}: cannot write the gain file ({exc.strerror or exc}); any previous file "
                            "there is unchanged") from None
    print("\n".join(summary_lines(result, written, fmt)))
    if args.plots is not None:  # the analysis of `compliantctl analyze` on the gain file just written
        model, _, _ = plant_from_gains(result.gains, written)
        analysis = analyze_loop(model, result.gains.controller)
        plots = write_loop_plots(analysis, args.plots, dict(result.gains.metadata.get("units", {})))
        print(f"wrote {', '.join(str(p) for p in plots)}")
    return 0
