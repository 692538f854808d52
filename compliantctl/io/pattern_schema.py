"""The schema of pattern files (``compliantctl-pattern/1``), as data.

:func:`compliantctl.io.pattern_file.read_pattern` reads through tables bound to these sections
(:mod:`compliantctl.io.schema`); ``docs/reference/pattern-files.md`` is generated from them. The
defaults of ``[preview]`` and ``[foot]`` are those of
:class:`~compliantctl.walking.patterns.PreviewSpec` and :class:`~compliantctl.walking.patterns.FootGeometry`.
"""

from __future__ import annotations

from ..walking.patterns import DANCE_TRANSITIONS, SIDES, TRANSFER_SHAPES, FootGeometry, PreviewSpec
from .schema import REQUIRED, Key, Section

__all__ = ["PATTERN_SCHEMA", "PATTERN_FILE", "PREVIEW", "FOOT", "WALKING", "DANCING"]

PATTERN_SCHEMA = "compliantctl-pattern/1"


def _q(name: str, unit: str, doc: str, default=REQUIRED, constraint: str = "") -> Key:
    return Key(name=name, value="quantity", unit=unit, doc=doc, default=default, constraint=constraint)


_P, _F = PreviewSpec(), FootGeometry()
#: ``[preview]``: the ZMP preview controller (Kajita et al. 2003).
PREVIEW = Section(name="[preview]", doc="The cart-table ZMP preview controller (optional; Kajita et al. 2003 "
                  "defaults).", keys=(
    _q("sample_time", "s", "T, of the pattern and of the preview controller.", _P.sample_time, "> 0; <= 1 s"),
    _q("preview_time", "s", "The preview horizon; at least the step time when walking.", _P.preview_time, "> 0"),
    _q("error_weight", "1", "Q_e [1/m^2], the weight of the ZMP error.", _P.error_weight, "> 0"),
    _q("state_weight", "1", "Q_x, the weight of the state increments.", _P.state_weight, ">= 0"),
    _q("input_weight", "1", "R [1/(m/s^3)^2], the weight of the jerk increments.", _P.input_weight, "> 0")))
#: ``[foot]``: the soles, rectangles.
FOOT = Section(name="[foot]", doc="The soles (rectangles; optional).", keys=(
    _q("length", "m", "The sole's length.", _F.length, "> 0"),
    _q("width", "m", "The sole's width.", _F.width, "> 0"),
    _q("center_offset", "m", "How far the sole's centre lies ahead of the sole frame (under the ankle).",
       _F.center_offset, "|x| < length / 2")))
_STANDING = (_q("start_standing", "s", "Standing still before the motion.", 1.0, ">= 0"),
             _q("stop_standing", "s", "Standing still after it.", 1.0, ">= 0"))
#: ``[walking]``: footsteps on a straight line.
WALKING = Section(name="[walking]", doc="A straight walk (exactly one of [walking] and [dancing]).", keys=(
    _q("step_length", "m", "The length of each step.", constraint=">= 0"),
    _q("step_time", "s", "The time of one step; or `gait_cycle` (two steps).", None, "> 0"),
    _q("gait_cycle", "s", "The time of two steps; or `step_time`.", None, "> 0"),
    _q("step_width", "m", "From the walking line to each sole's centre (more than half the foot width).",
       constraint="> 0"),
    _q("foot_lift", "m", "How high the swing sole lifts.", constraint=">= 0"),
    _q("double_support_fraction", "1", "The part of each step with both feet down (`0.2`, `\"20 %\"`).",
       constraint="in (0, 1)"),
    Key(name="steps", value="integer", doc="The number of steps (the last closes the feet).", constraint="2 .. 10000"),
    Key(name="first_support", value="string", default="right", choices=SIDES, doc="The foot that stands first."),
    Key(name="transfer", value="string", default="smooth", choices=TRANSFER_SHAPES,
        doc="How the ZMP moves from foot to foot."),
    _q("transfer_end_speed", "1", "With `smooth`: the ZMP's speed at both ends of its transfer over the transfer's "
       "mean speed, λ: s(τ) = (1 − λ)(10τ³ − 15τ⁴ + 6τ⁵) + λτ (0: the quintic, 1: linear).", 0.0, "in [0, 1]")) + _STANDING)
_WALKING_DOC = {k.name: k for k in WALKING.keys}
#: ``[dancing]``: the quasi-dancing ZMP of eqs. (3.1)-(3.2).
DANCING = Section(name="[dancing]", doc="A quasi-dancing motion, the ZMP of eqs. (3.1)–(3.2) of the deliverable "
                  "(exactly one of [walking] and [dancing]).", keys=(
    _q("amplitude_x", "m", "A_x, the forward amplitude.", constraint=">= 0"),
    _q("amplitude_y", "m", "A_y, the lateral amplitude.", constraint=">= 0"),
    Key(name="k", value="integer", constraint="even, 2 .. 1000",
        doc="The frequency ratio of the forward to the lateral motion (even: the path closes)."),
    _q("omega", "rad/s", "ω, the lateral angular frequency.", constraint="> 0"),
    _q("offset", "m", "d, the forward offset of the path."),
    _q("offset_y", "m", "The lateral centre of the path from the middle between the feet (towards the left "
       "foot): y = A_y sin(ωt) + offset_y.", default=0.0),
    Key(name="cycles", value="integer", constraint="1 .. 100000", doc="The number of lateral periods."),
    _q("entry_time", "s", "The time to move from standing onto the path.",
       constraint="> 0; with `spline`, short enough to keep the ZMP on the soles"),
    Key(name="exit_time", value="quantity", unit="s", default=None, default_doc="`entry_time`",
        doc="The time to move from the path back to standing.",
        constraint="> 0; with `spline`, short enough to keep the ZMP on the soles"),
    Key(name="entry_shape", value="string", default="spline", choices=DANCE_TRANSITIONS,
        doc="`spline`: the deliverable's quintic in position from standing to the path's start (it overshoots "
            "the path); `envelope`: the path scaled about the standing ZMP by 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ "
            "(A_x, A_y, d, offset_y ramped together; it stays between standing and the path)."),
    Key(name="exit_shape", value="string", default="spline", choices=DANCE_TRANSITIONS,
        doc="The same for the way back (the envelope from 1 to 0)."),
    _WALKING_DOC["step_width"]) + _STANDING)
#: The top level of a pattern file.
PATTERN_FILE = Section(name="top level", doc="A pattern file (`compliantctl pattern FILE -o OUT`).", keys=(
    Key(name="schema", value="string", doc=f'`"{PATTERN_SCHEMA}"` (required).'),
    Key(name="name", value="string", default=None, check_default=False, default_doc="the file's stem",
        doc="The pattern's name."),
    Key(name="plant", value="string", default=None, default_doc="none",
        doc="The legs plant file (relative to this file); `compliantctl pattern` needs it."),
    _q("com_height", "m", "The COM height the cart-table model holds.", constraint="> 0; <= 10 m"),
    Key(name="stages", value="integer", default=2, constraint="1 .. 2",
        doc="1: the cart-table plan only; 2: with the multibody correction."),
    Key(name="preview", value="table", section=PREVIEW, default={}, default_doc="the defaults", doc=PREVIEW.doc),
    Key(name="foot", value="table", section=FOOT, default={}, default_doc="the defaults", doc=FOOT.doc),
    Key(name="walking", value="table", section=WALKING, default=None, default_doc="one of the two", doc=WALKING.doc),
    Key(name="dancing", value="table", section=DANCING, default=None, default_doc="one of the two", doc=DANCING.doc),
))
