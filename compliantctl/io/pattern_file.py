"""Pattern files: TOML descriptions of a walking or quasi-dancing pattern (``designs/*-walk.toml``).

Layout (reference: ``docs/patterns.md``; ``designs/ccub-walk.toml`` and ``ccub-dance.toml`` are
complete, commented examples)::

    schema = "compliantctl-pattern/1"
    name = "ccub-walk"
    plant = "../plants/ccub-legs.toml"   # the legs, relative to this file (`compliantctl pattern` needs it)
    com_height = "0.36 m"                # held constant by the cart-table model
    stages = 2                           # 1: cart-table plan only; 2: multibody correction

    [preview]                            # optional, Kajita et al. 2003 defaults
    sample_time = "5 ms"
    preview_time = "1.6 s"               # at least the step time for walking
    error_weight = 1.0                   # Q_e [1/m^2]
    state_weight = 0.0                   # Q_x
    input_weight = 1e-6                  # R [1/(m/s^3)^2]

    [foot]                               # optional: the soles (rectangles)
    length = "0.14 m"
    width = "0.07 m"
    center_offset = "0.02 m"             # sole centre ahead of the sole frame

    [walking]                            # exactly one of [walking] and [dancing]
    step_length = "0.10 m"
    gait_cycle = "3 s"                   # or step_time = "1.5 s" (a gait cycle is two steps)
    step_width = "0.064 m"               # walking line to each sole centre
    foot_lift = "0.03 m"
    double_support_fraction = 0.2        # in (0, 1), or "20 %"
    steps = 4
    first_support = "right"              # right | left
    transfer = "smooth"                  # smooth | linear
    transfer_end_speed = 0.0             # smooth: the ZMP's speed at the transfer's ends / its mean, in [0, 1]
    start_standing = "1 s"
    stop_standing = "2 s"

    [dancing]                            # eqs. (3.1)-(3.2)
    amplitude_x = "0.02 m"
    amplitude_y = "0.03 m"
    k = 2                                # even
    omega = "6.283185 rad/s"
    offset = "0.02 m"                    # d
    cycles = 3
    entry_time = "1 s"
    exit_time = "1 s"                    # default: entry_time
    entry_shape = "spline"               # spline (the deliverable's) | envelope
    exit_shape = "spline"
    step_width = "0.064 m"
    start_standing = "1 s"
    stop_standing = "2 s"

Values are SI numbers or quantity strings (the units grammar of every input file). Unknown keys,
wrong units and out-of-range values are errors that name the file, the key, the value and what
was expected.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import PatternError
from ..walking.patterns import (DANCE_TRANSITIONS, SIDES, TRANSFER_SHAPES, DancingSpec, FootGeometry, PatternSpec,
                                PreviewSpec, WalkingSpec)
from ..walking.reference import check_dance_transitions
from .pattern_schema import PATTERN_FILE, PATTERN_SCHEMA
from .tables import Table, read_toml

__all__ = ["PATTERN_SCHEMA", "read_pattern"]


def _fraction(t: Table, key: str) -> float:
    value = t.quantity(key, "1")
    if not 0 < value < 1:
        raise t.fail(key, f"{t.data[key]!r} is outside (0, 1); expected the part of each step with both feet on "
                          "the ground, e.g. 0.2 or \"20 %\"")
    return value


def _walking(t: Table) -> WalkingSpec:
    if "gait_cycle" in t and "step_time" in t:
        raise t.fail("step_time", "give either step_time or gait_cycle (two steps), not both")
    if "gait_cycle" in t:
        step_time = t.quantity("gait_cycle", "s", positive=True) / 2
    elif "step_time" in t:
        step_time = t.quantity("step_time", "s", positive=True)
    else:
        raise t.missing(("step_time", "gait_cycle"))
    transfer = t.string("transfer", "smooth", choices=TRANSFER_SHAPES)
    end_speed = t.quantity("transfer_end_speed", "1", 0.0, nonnegative=True, high=1.0)
    if end_speed and transfer != "smooth":
        raise t.fail("transfer_end_speed", f"{t.data['transfer_end_speed']!r} with transfer = {transfer!r}; it blends "
                                           "the \"smooth\" transfer towards linear: expected transfer = \"smooth\" "
                                           "(or no transfer_end_speed)")
    spec = WalkingSpec(
        step_length=t.quantity("step_length", "m", nonnegative=True),
        step_time=step_time,
        step_width=t.quantity("step_width", "m", positive=True),
        foot_lift=t.quantity("foot_lift", "m", nonnegative=True),
        double_support_fraction=_fraction(t, "double_support_fraction"),
        steps=t.integer("steps", low=2, high=10_000),
        first_support=t.string("first_support", "right", choices=SIDES),
        transfer=transfer,
        start_standing=t.quantity("start_standing", "s", 1.0, nonnegative=True),
        stop_standing=t.quantity("stop_standing", "s", 1.0, nonnegative=True),
        transfer_end_speed=end_speed)
    t.finish()
    return spec


def _dancing(t: Table) -> DancingSpec:
    k = t.integer("k", low=2, high=1000)
    if k % 2:
        raise t.fail("k", f"{k!r} is odd; expected an even integer (eq. 3.1: the ZMP path closes only for even k)")
    spec = DancingSpec(
        amplitude_x=t.quantity("amplitude_x", "m", nonnegative=True),
        amplitude_y=t.quantity("amplitude_y", "m", nonnegative=True),
        k=k,
        omega=t.quantity("omega", "rad/s", positive=True),
        offset=t.quantity("offset", "m"),
        offset_y=t.quantity("offset_y", "m", 0.0),
        cycles=t.integer("cycles", low=1, high=100_000),
        entry_time=t.quantity("entry_time", "s", positive=True),
        exit_time=t.quantity("exit_time", "s", None, positive=True),
        entry_shape=t.string("entry_shape", "spline", choices=DANCE_TRANSITIONS),
        exit_shape=t.string("exit_shape", "spline", choices=DANCE_TRANSITIONS),
        step_width=t.quantity("step_width", "m", positive=True),
        start_standing=t.quantity("start_standing", "s", 1.0, nonnegative=True),
        stop_standing=t.quantity("stop_standing", "s", 1.0, nonnegative=True))
    t.finish()
    return spec


def _preview(t: Table) -> PreviewSpec:
    d = PreviewSpec()
    spec = PreviewSpec(sample_time=t.quantity("sample_time", "s", d.sample_time, positive=True, high=1.0),
                       preview_time=t.quantity("preview_time", "s", d.preview_time, positive=True),
                       error_weight=t.quantity("error_weight", "1", d.error_weight, positive=True),
                       state_weight=t.quantity("state_weight", "1", d.state_weight, nonnegative=True),
                       input_weight=t.quantity("input_weight", "1", d.input_weight, positive=True))
    if spec.preview_time < spec.sample_time:
        raise t.fail("preview_time", f"{t.data.get('preview_time')!r} is shorter than one sample "
                                     f"({spec.sample_time:g} s)")
    t.finish()
    return spec


def _foot(t: Table) -> FootGeometry:
    d = FootGeometry()
    length = t.quantity("length", "m", d.length, positive=True)
    offset = t.quantity("center_offset", "m", d.center_offset)
    if abs(offset) >= length / 2:
        raise t.fail("center_offset", f"{offset:g} m puts the sole's centre off the sole (length {length:g} m); "
                                      f"expected |offset| < {length / 2:g} m")
    spec = FootGeometry(length=length, width=t.quantity("width", "m", d.width, positive=True), center_offset=offset)
    t.finish()
    return spec


def read_pattern(path: str | Path) -> PatternSpec:
    """Read and check a pattern file.

    Parameters
    ----------
    path : str or Path
        The TOML pattern file.

    Returns
    -------
    PatternSpec
        SI values; ``plant`` resolved against the file's folder.

    Raises
    ------
    PatternError
        Naming the file, the key, the value and what was expected.
    """
    path = Path(path)
    top = Table(read_toml(path, PatternError, "pattern file"), str(path), "", PatternError, schema=PATTERN_FILE)
    top.schema(PATTERN_SCHEMA, required=True)
    name = top.string("name", path.stem)
    plant = None
    if "plant" in top:
        plant = (path.parent / top.string("plant")).resolve()
        if not plant.is_file():
            raise top.fail("plant", f"{top.data['plant']!r}: plant file {plant} not found")
    com_height = top.quantity("com_height", "m", positive=True, high=10.0)
    stages = top.integer("stages", 2, low=1, high=2)
    preview = _preview(top.table("preview", {}))
    foot = _foot(top.table("foot", {}))
    kinds = [k for k in ("walking", "dancing") if k in top]
    if len(kinds) != 1:
        raise top.fail("walking", f"expected exactly one of the tables [walking] and [dancing], found "
                                  f"{['[' + k + ']' for k in kinds] or 'neither'}")
    motion = _walking(top.table("walking")) if kinds[0] == "walking" else _dancing(top.table("dancing"))
    top.finish()
    if isinstance(motion, WalkingSpec) and preview.preview_time < motion.step_time:
        raise PatternError(f"{path}: [preview] preview_time: {preview.preview_time:g} s is shorter than the step time "
                           f"{motion.step_time:g} s of [walking]; expected at least the step time so that the preview "
                           "sees the next foothold (Kajita et al. 2003: 1.6 s for 0.8 s steps)")
    if motion.step_width <= foot.width / 2:
        raise PatternError(f"{path}: [{kinds[0]}] step_width: {motion.step_width:g} m makes the feet overlap (foot "
                           f"width {foot.width:g} m); expected more than {foot.width / 2:g} m from the middle to each "
                           "sole's centre")
    try:
        spec = PatternSpec(name=name, motion=motion, com_height=com_height, preview=preview, foot=foot, plant=plant,
                           stages=stages)
        if isinstance(motion, DancingSpec):  # a spline too long for the soles is refused here, naming the file
            check_dance_transitions(motion, foot)
    except PatternError as exc:
        raise PatternError(f"{path}: {exc}") from None
    return spec
