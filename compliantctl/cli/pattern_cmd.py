"""``compliantctl pattern PATTERN_FILE -o OUT.npz|OUT.csv [--quiet]``.

Reads the pattern file and its legs plant, generates the pattern in one or two stages
(:func:`compliantctl.walking.two_stage.generate_pattern`), writes the trajectory atomically
(:mod:`compliantctl.io.pattern_output`) and prints the peak multibody-ZMP error of each stage
and the peak joint speeds and gearbox torques against their limits (URDF velocity limits,
catalog peak torques). Exit 0 when every peak is within its limit, 1 when one is not
(the trajectory is still written), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import PatternError
from ..io.pattern_file import read_pattern
from ..io.pattern_output import write_trajectory
from ..io.plant_file import read_plant
from ..legs.engine import load_engine
from ..legs.linearize import LegsParams
from ..walking.reference import step_at
from ..walking.two_stage import PatternTrajectory, generate_pattern

__all__ = ["register", "run", "limit_lines"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``pattern`` subcommand (``PATTERN_FILE -o OUT [--quiet]``) to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of ``compliantctl``'s parser; the new parser's ``func`` is :func:`run`.
    """
    p = sub.add_parser("pattern", help="generate a walking or quasi-dancing pattern (ZMP preview control, two stages)")
    p.add_argument("pattern_file", help="TOML pattern file (see designs/ccub-walk.toml)")
    p.add_argument("-o", "--output", type=Path, required=True, help="trajectory file to write (.npz or .csv)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (shown only on a terminal)")
    p.set_defaults(func=run)


def _progress_bar(label: str, done: int, total: int) -> None:
    if done == total or done % max(1, total // 50) == 0:
        filled = int(40 * done / total)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (40 - filled)}] {done}/{total}")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def limit_lines(traj: PatternTrajectory, legs: LegsParams) -> tuple[list[str], bool]:
    """Lines on the peak joint speeds and gearbox torques against the URDF and catalog limits, and whether all are within.

    For each joint j, the peak |θ'_j| [rad/s] is compared with the URDF's velocity limit of that
    joint. For each drive i (the legs' actuators in order, drive i named after joint i), through
    the model's transmission R (coupled rows for a cable-differential waist, the identity for one
    harmonic drive per joint):

    * the peak speed of its drive side |(R θ')_i| [rad/s] (the deflection rate left out) with its
      no-load speed at the supply voltage, V / |N K_b| (catalog back-EMF constant reflected
      through the gearbox ratio N; no limit without a supply voltage);
    * the peak gearbox torque |τ_s,i|, τ_s = R⁻ᵀ τ [N m], with the catalog ``peak_torque`` of its
      gearbox (no limit for a drive without a gearbox).

    A peak over its limit is named with the joint or drive, its time [s], the step under way
    (:func:`~compliantctl.walking.reference.step_at`) and the support phase.

    Parameters
    ----------
    traj : PatternTrajectory
        The generated pattern: joint speeds [rad/s], joint torques [N m] and the transmission R.
    legs : LegsParams
        The legs it was generated on (URDF for the joint speed limits, drives for the catalog limits).

    Returns
    -------
    lines : list of str
        A header and one line per joint j and drive j: peak joint speed and its URDF limit
        [rad/s], peak drive speed and its no-load speed [rad/s], peak gearbox torque and its limit
        [N m], and ``ok`` or what is over.
    ok : bool
        True when every peak is within its limit.
    """
    engine = load_engine(legs.urdf, legs.joint_names, dict(legs.locked_joints), legs.lock_unlisted)
    speed_limits = np.array(engine.model.velocityLimit)[engine.idx_v]
    gearbox_torques = traj.gearbox_torques
    drive_speeds = traj.joint_velocities @ traj.transmission.T
    reference = traj.plans[0].reference if traj.plans else None

    def when(k: int) -> str:
        step = step_at(reference, float(traj.time[k])) if reference is not None else "standing"
        return f"at t = {traj.time[k]:.3f} s ({step}, {traj.phase[k]} support)"
    ok = True
    lines = [f"  {'joint / drive':<16}{'speed':>11}{'URDF':>6}{'drive speed':>15}{'no-load':>8}"
             f"{'gearbox torque':>17}{'limit':>6}  at"]
    for j, (name, act) in enumerate(zip(traj.joint_names, legs.actuators)):
        k_speed = int(np.argmax(np.abs(traj.joint_velocities[:, j])))
        k_drive = int(np.argmax(np.abs(drive_speeds[:, j])))
        k_torque = int(np.argmax(np.abs(gearbox_torques[:, j])))
        speed, drive_speed = abs(traj.joint_velocities[k_speed, j]), abs(drive_speeds[k_drive, j])
        torque = abs(gearbox_torques[k_torque, j])
        drive = act.drive
        no_load = drive.supply_voltage / abs(drive.back_emf_constant) if drive.back_emf_constant else float("inf")
        torque_limit = drive.gearbox.peak_torque if drive.gearbox is not None else float("inf")
        over = []
        if speed > speed_limits[j]:
            over.append(f"joint {name}: speed over the URDF limit {when(k_speed)}")
        if drive_speed > no_load:
            over.append(f"drive {act.joint}: speed over its no-load speed at {drive.supply_voltage:g} V {when(k_drive)}")
        if torque > torque_limit:
            over.append(f"drive {act.joint}: gearbox torque over the catalog peak {when(k_torque)}")
        ok = ok and not over
        lines.append(f"  {name:<16}{speed:>5.3f} rad/s{speed_limits[j]:>6.3g}{drive_speed:>9.3f} rad/s{no_load:>8.3g}"
                     f"{torque:>13.2f} N*m{torque_limit:>6.3g}  {'; '.join(over) or 'ok'}")
    return lines, ok


def run(args: argparse.Namespace) -> int:
    """Generate the pattern of ``args.pattern_file``, write it to ``args.output`` and print the peaks.

    Prints the pattern's sample count, sample time [ms] and duration [s], the peak
    multibody-ZMP error of each stage [mm], and :func:`limit_lines`. The trajectory is written
    even when a limit is exceeded.

    Parameters
    ----------
    args : argparse.Namespace
        ``pattern_file`` (TOML pattern file naming a legs plant), ``output`` (``.npz`` or
        ``.csv`` path) and ``quiet`` (no progress bar; it is shown only when stderr is a terminal).

    Returns
    -------
    int
        Exit code: 0 when every peak speed and torque is within its limit, 1 when one is not.

    Raises
    ------
    PatternError
        Bad input (exit 2 from the CLI): a bad pattern file, a pattern without a legs plant,
        another output suffix, an unreachable pattern, or an unwritable output.
    PlantFileError
        A bad plant file (exit 2).
    """
    spec = read_pattern(args.pattern_file)
    if spec.plant is None:
        raise PatternError(f"{args.pattern_file}: plant: the pattern names no legs plant; add plant = "
                           "\"../plants/ccub-legs.toml\" (the whole-body inverse kinematics needs the legs)")
    plant = read_plant(spec.plant)
    if not isinstance(plant.params, LegsParams):
        raise PatternError(f"{args.pattern_file}: plant: {spec.plant} is a {plant.builder!r} plant; a pattern needs "
                           "a legs plant (builder = \"legs\")")
    suffix = args.output.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise PatternError(f"{args.output}: unknown trajectory format {args.output.suffix!r}; expected .npz or .csv")
    show = not args.quiet and sys.stderr.isatty()
    traj = generate_pattern(spec, plant.params, progress=_progress_bar if show else None)
    written = write_trajectory(traj, args.output)
    lines = [f"pattern {spec.name} on {plant.params.name} ({spec.plant}): {traj.time.size} samples of "
             f"{traj.sample_time * 1e3:g} ms, {traj.time[-1]:.2f} s"]
    for s, err in enumerate(traj.peak_zmp_errors, start=1):
        lines.append(f"  stage {s}: peak multibody-ZMP error {err * 1e3:.2f} mm")
    limits, ok = limit_lines(traj, plant.params)
    lines += limits + [f"wrote {written}"]
    print("\n".join(lines))
    return 0 if ok else 1
