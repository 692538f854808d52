"""``compliantctl analyze GAIN_FILE [--plots DIR] [--skew SIGMA]``: closed-loop analysis of a gain file.

The plant is the one the gain file records (plant file checked against its SHA-256, plus the
recorded plant changes, as ``verify`` builds it), sampled as the design's checks sample it
(:func:`compliantctl.synthesis.analyze_loop`). Prints per loop (broken at each actuator, the
others closed) the disk margin with the gain and phase it guarantees, the classical gain and
phase margins with their frequencies, the peaks of |S| and |T| and the bandwidth ω_B of S, and
per reference the tracking bandwidth. ``--plots DIR`` writes the figures into DIR, replaced as a
whole. Exit 0 done (a stable loop), 1 the closed loop is unstable, 2 bad input, 3 internal error.
"""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

from ..errors import ParameterError
from ..io.atomic import replaced_directory
from ..io.gain_file import load_gains
from ..synthesis import analyze_loop
from ..io.gain_plant import plant_from_gains
from .display import deg_text, gain_text, hz_text

__all__ = ["register", "run", "analysis_lines", "write_loop_plots", "PLOTS"]

#: The figures ``--plots`` writes: file name → plotting function name.
PLOTS = {"loop-bode.png": "loop_bode_plot", "disk-margin.png": "disk_margin_plot",
         "nichols.png": "nichols_plot", "closed-loop-responses.png": "closed_loop_response_plot"}


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``compliantctl`` subparsers.
    """
    p = sub.add_parser("analyze", help="closed-loop analysis of a gain file: loops, disk margins, S and T, Nichols",
                       description="Loop broken at each actuator with the others closed, on the plant the gain "
                                   "file records sampled as the design checks it. Exit 0: stable closed loop; "
                                   "1: unstable; 2: bad input; 3: internal error.")
    p.add_argument("gain_file", help="gain file written by `compliantctl design`")
    p.add_argument("--plots", type=Path, default=None, metavar="DIR",
                   help="write " + ", ".join(PLOTS) + " into DIR (replaced as a whole)")
    p.add_argument("--skew", type=float, default=0.0, metavar="SIGMA",
                   help="skew of the disk margin (default 0: symmetric; 1 modulus margin, -1 on T)")
    p.add_argument("--plant", metavar="FILE", default=None,
                   help="analyse on this plant file instead of the recorded one (as verify --plant)")
    p.set_defaults(func=run)


def analysis_lines(analysis) -> list[str]:
    """The printout of a :class:`~compliantctl.synthesis.LoopAnalysis`, one string per line.

    Parameters
    ----------
    analysis : LoopAnalysis
        From :func:`compliantctl.synthesis.analyze_loop`.

    Returns
    -------
    list of str
        Frequencies in Hz, phases in degrees, gains absolute and in dB (display only).
    """
    rho = float(max(abs(analysis.poles))) if analysis.poles.size else 0.0
    out = [f"closed loop: {analysis.poles.size} poles, spectral radius {rho:.6f} "
           f"({'stable' if analysis.stable else 'UNSTABLE'}); Ts = {analysis.Ts * 1e3:g} ms, "
           f"Nyquist {hz_text(math.pi / analysis.Ts)}",
           f"loops broken at each actuator, the others closed (disk skew {analysis.skew:g}):"]
    for lp in analysis.loops:
        m = lp.margins
        low, high = lp.disk_gain_range
        out += [f"  {lp.actuator}:",
                f"    disk margin {lp.disk_margin:.3g} at {hz_text(lp.disk_margin_frequency)}: gain x[{low:.3g}, "
                f"{'inf' if not math.isfinite(high) else f'{high:.3g}'}], phase ±{deg_text(lp.disk_phase_margin)}",
                f"    gain margin {gain_text(m.gain_margin)} at {hz_text(m.phase_crossover)}"
                + (f", gain reduction margin {gain_text(m.gain_reduction_margin)}" if m.gain_reduction_margin > 0 else ""),
                f"    phase margin {deg_text(m.phase_margin)} at {hz_text(m.gain_crossover)}",
                f"    max |S| {lp.peak_sensitivity:.3g} ({20 * math.log10(lp.peak_sensitivity):.1f} dB), "
                f"max |T| {lp.peak_complementary_sensitivity:.3g}, modulus margin {m.modulus_margin:.3g}",
                f"    bandwidth (|S| = -3 dB from below) {hz_text(lp.bandwidth)}"]
    for ref, bw in analysis.tracking_bandwidths.items():
        out.append(f"tracking bandwidth ref_{ref} -> {ref} (-3 dB): {hz_text(bw)}")
    return out


def write_loop_plots(analysis, directory: Path, units, option: str = "--plots") -> list[Path]:
    """Write the closed-loop figures (:data:`PLOTS`) of an analysis into ``directory``, replaced as a whole.

    Used by ``compliantctl analyze --plots`` and ``compliantctl design --plots``.

    Parameters
    ----------
    analysis : LoopAnalysis
        From :func:`compliantctl.synthesis.analyze_loop`.
    directory : Path
        The directory to (re)create; a previous one is replaced only once every figure is written.
    units : Mapping
        Signal name -> unit (the gain file's ``units``), for the closed-loop responses' axes.
    option : str, optional
        The command-line option named in the error message.

    Returns
    -------
    list of Path
        The files written, in the order of :data:`PLOTS`.

    Raises
    ------
    ParameterError
        When the directory cannot be written (any previous directory there is unchanged).
    """
    import matplotlib.pyplot as plt  # pyplot: only when drawing (start-up time)

    from ..plotting import loop_plots  # matplotlib: only when drawing (start-up time)

    written = []
    try:
        with replaced_directory(directory) as tmp:
            for name, function in PLOTS.items():
                draw = getattr(loop_plots, function)
                fig = draw(analysis, units=units) if function == "closed_loop_response_plot" else draw(analysis)
                try:
                    buffer = io.BytesIO()
                    fig.savefig(buffer, format="png", dpi=110)
                    (tmp / name).write_bytes(buffer.getvalue())
                finally:
                    plt.close(fig)
                written.append(directory / name)
    except OSError as exc:
        raise ParameterError(f"{option} {directory}: cannot write the plots ({exc.strerror or exc}); any "
                             "previous directory there is unchanged") from None
    return written


def run(args: argparse.Namespace) -> int:
    """Analyse the gain file's loop, print it and write the plots.

    Parameters
    ----------
    args : argparse.Namespace
        ``gain_file``, ``plots`` (directory or None), ``skew``, ``plant`` (file or None).

    Returns
    -------
    int
        0 for a stable closed loop, 1 for an unstable one (bad input raises, exit 2).
    """
    if not math.isfinite(args.skew):
        raise ParameterError(f"--skew: expected a finite number, got {args.skew!r}")
    gains = load_gains(args.gain_file)
    model, source, notes = plant_from_gains(gains, args.gain_file, args.plant)
    analysis = analyze_loop(model, gains.controller, skew=args.skew)
    print(f"analysing {args.gain_file} on plant {model.name!r} from {source}")
    for note in notes:
        print(f"  note: {note}")
    print("\n".join(analysis_lines(analysis)))
    if args.plots is not None:
        written = write_loop_plots(analysis, args.plots, dict(gains.metadata.get("units", {})))
        print(f"wrote {', '.join(str(p) for p in written)}")
    return 0 if analysis.stable else 1
