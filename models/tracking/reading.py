"""Scenario 3's open choices, each declared once (abm.options): the ``Reading`` of the
paper's gaps in Algorithm 4, its presets and the trait law it picks.

Validation, the kernel's named record (models/tracking/params.py), the explore space
(analysis/readings.py) and the docs table (docs/scenarios/tracking-options.md) are made
from these declarations.
"""

# (No ``from __future__ import annotations``: dataclasses would look the string annotations
# up in the module Reading names as its own, models.tracking.model, not imported yet here.)

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from abm.errors import UsageError
from abm.laws import RelativeRewardLaw, RewardNormalisedLaw
from abm.options import Options, either, flag, option
from abm.scenarios import register_dataclass
from abm.traits import DENOMINATOR_TOL
from abm.validation import check_choice

#: shot_model -> (factor f, weight c of the neighbours' gradient sum in eq. 46-47).
SHOT_MODELS: dict[str, tuple[float, float]] = {
    "eq46": (0.01, 1.0),  # eq. (46)
    "eq47": (0.1, 10.0),  # eq. (47)
    "eq47-10pct": (0.01, 10.0),  # "10% of the value in (47)", Figures 6-8
}

#: Table 5: rows are actions (uphill, downhill), columns states (high risk, low risk).
TABLE5 = ((-1.0, 5.0), (4.0, -2.0))

#: Reading.e3_form as the kernel reads it (the record's ``e3_form``)
E3_DOT, E3_NORM, E3_FIELD = 0, 1, 2
#: Reading.e3_form -> the kernel's code for it
E3_FORMS = {"dot": E3_DOT, "norm": E3_NORM, "field": E3_FIELD}
#: Reading.robot_sign -> the sign of sum grad R_j in the direction (eq. 39) and the risk (eq. 41)
ROBOT_SIGNS = {"as-written": (1.0, 1.0), "plus": (1.0, -1.0), "minus": (-1.0, 1.0)}
#: The length scales' accepted range (robot_sigma, speed, shielding's reach).
LENGTHS = dict(low=1e-3, high=1e6)


@register_dataclass  # a sweep over readings can be read back from its folder
@dataclass(frozen=True)
class Reading(Options):
    """Every choice where the paper leaves a gap (see docs/paper-notes.md, Scenario 3, and
    the generated table docs/scenarios/tracking-options.md)."""

    # Its sweep identity (``module:QualName``, stored in results folders and pickles) is the
    # module that has always exported it: models.tracking.model re-exports it.
    __module__ = "models.tracking.model"
    #: The explored options in the order they joined ``abm explore``'s space: append a new
    #: one (with its default first), and every reading number keeps its meaning. (Not
    #: annotated: a class attribute, not a field.)
    EXPLORE_ORDER = (
        "f_max_field", "robot_sign", "p_high_form", "shielding", "return_path",
        "shot_after_move", "shot_form", "trait_clip", "trait_denominator", "reward_scale",
        "neighbours",
        # issue 17
        "gradient_floor", "trait_tol", "fear_bump", "skip_first_update", "shield_radius",
        "renormalise", "utility_form", "e3_form", "robot_updates",
    )  # fmt: skip

    neighbours: str = either(
        "active", "unshot",
        'Whose fields a robot sums: "active" (out and not shot) or "unshot" (also those still '
        'waiting at the base, the literal "j in Robots" of Algorithm 4).',
        paper="Algorithm 4, steps 6-7",
        kernel_doc="the swarm's neighbour mask: waiting robots' entries 0 or 1",
    )  # fmt: skip
    reward_scale: str = either(
        "direction-cosine", "raw",
        '"direction-cosine": E1, E2 use unit gradients and E3 is divided by the largest '
        "single-robot gradient; \"raw\": the paper's unscaled dot products.",
        field="raw", paper="eq. (38)", kernel_doc="(also `e3scale`, `e3c`: params.py)",
    )  # fmt: skip
    trait_denominator: str = either(
        "delta-reward", "reward",
        '"delta-reward": Delta E_i / sum Delta E_j (eq. 26); "reward": / sum E_j (eq. 45).',
        field="delta_den", default_code=True, paper="eq. (26), (45)",
    )  # fmt: skip
    gradient_floor: float = option(
        1e-9,
        "A gradient (or sum of gradients) weaker than this fraction of one source's peak "
        "gradient counts as none: its direction cosine is 0 and a robot with a weaker "
        "combined gradient does not move (rounding noise in exactly cancelling sums would "
        "otherwise pick a random direction).",
        low=0, paper="eq. (39)-(40)", explore=(1e-9, 1e-3),
        kernel_doc="`floor_r`, `floor_t` = value x each source's peak gradient (params.py)",
    )  # fmt: skip
    trait_tol: float = option(
        DENOMINATOR_TOL, "Below this |denominator| the trait step is zero.",
        low=0, paper="eq. (26), (45)", kernel="value", field="tol",
        explore=(DENOMINATOR_TOL, 1e-3),
    )  # fmt: skip
    trait_clip: float | None = option(
        1.0, "Each component of Delta gamma clipped to [-clip, clip] (None: no clipping).",
        low=0, low_inclusive=False, none=True, paper="eq. (44)",
        kernel=lambda clip: float("inf") if clip is None else float(clip), field="clip",
        kernel_doc="value, inf for None", explore=(1.0, None),
    )  # fmt: skip
    skip_first_update: bool = flag(
        True, "No trait update on a robot's first step (it has no previous reward).",
        field="skip_first", paper="Algorithm 4, steps 12-13",
    )  # fmt: skip
    shot_form: str = either(
        "field", "gradient",
        '"field": P(shot) = f T(p) / K; "gradient": f |grad T - c sum grad R| / F_max '
        "(eq. 46-47).",
        field="shot_gradient", paper="eq. (46)-(47)",
    )  # fmt: skip
    shot_after_move: bool = flag(
        True, "Shoot at the position after the move (else before it, where the gradients "
        "were taken).",
        field="after_move", paper="Algorithm 4, steps 14-15",
    )  # fmt: skip
    return_path: str = either(
        "straight", "retrace", 'Home "straight" at speed 1, or "retrace" the outward track.',
        field="straight", default_code=True, paper="Algorithm 4, step 16",
    )  # fmt: skip
    fear_bump: float = option(
        0.2, "Added to fear when shot, before renormalising.",
        low=0, paper='sec. 4.5 ("fear increases")', explore=(0.2, 0.5),
        kernel_doc="the `fear_bump` argument of mission_step",
    )  # fmt: skip
    robot_sigma: float = option(
        4.0, "Standard deviation of a robot's field.", **LENGTHS, paper="Algorithm 4, step 2",
        kernel_doc="`kr`, `cgrad`, `ar`, `e3scale`, `e3c`, `floor_r`, `near2` (params.py)",
    )  # fmt: skip
    speed: float = option(
        1.0, "Distance moved per step (|v| = 1 unit/s).", **LENGTHS, paper="sec. 4.5",
        kernel="value",
    )  # fmt: skip
    courageous_pick: str = option(
        "random", 'Which robots are the fixed courageous ones: "random" ids or the "first" to '
        "leave.",
        choices=("random", "first"), paper="sec. 4.5, Figures 6-8",
        kernel_doc="(the model's pick: which robots are not adaptive)",
    )  # fmt: skip
    shielding: float = option(
        0.0, "Neighbour shielding: P(shot) divided by 1 + shielding * n_near, n_near the "
        "other active robots within shield_radius robot_sigma of the shot point (0: none, "
        "the paper's text).",
        low=0, high=1e6, paper="(ours: not in the paper)", kernel="value", field="shield",
        explore=(0.0, 0.1, 0.3, 1.0),
    )  # fmt: skip
    p_high_form: str = either(
        "gradient", "field",
        'P(high risk) from "gradient": |grad T - sum grad R_j| / F_max (eq. 41, Algorithm 4 '
        'step 8), or "field": the field ratio T / F_max (eq. 33); minus the traits either way.',
        field="phigh_field", paper="eq. (33), (41)",
    )  # fmt: skip
    robot_sign: str = option(
        "as-written",
        "The sign of the robots' term: \"as-written\" (+ in the direction, eq. 39; - in the "
        'risk, eq. 41), "plus" (+ in both) or "minus" (- in both: the swarm repels).',
        choices=tuple(ROBOT_SIGNS), paper="eq. (39), (41)", kernel=ROBOT_SIGNS,
        field=("dir_sign", "ratio_sign"), explore=tuple(ROBOT_SIGNS),
    )  # fmt: skip
    f_max_field: str = either(
        "target", "total",
        'F_max ("the maximum field found so far", eq. 41) of the "target" field alone, or of '
        "the \"total\" field the robot senses, T plus the other robots' sum_j R_j.",
        field="fmax_total", paper="eq. (41)",
    )  # fmt: skip
    robot_updates: str = either(
        "sequential", "synchronous",
        '"sequential": robots in turn, each seeing the others\' positions already moved this '
        'step (Algorithm 4\'s "for i in Robots"); "synchronous": all on the step\'s start.',
        field="sync", paper="Algorithm 4, step 5",
    )  # fmt: skip
    e3_form: str = option(
        "dot",
        'E3 = sum_j grad R_j at the new point p +- u: "dot" with the direction moved, its '
        '"norm", or the "field" sum_j R_j there (scaled by A_R with "direction-cosine").',
        choices=tuple(E3_FORMS), paper="eq. (38), Algorithm 4 step 9", kernel=E3_FORMS,
        explore=tuple(E3_FORMS),
    )  # fmt: skip
    utility_form: str = either(
        "product", "additive",
        'U = expected payoff x J ("product", as written) or payoff + J ("additive").',
        field="additive", paper="eq. (35)",
    )  # fmt: skip
    renormalise: bool = flag(
        True, "Clip at 0 and renormalise the traits after step 13 and the fear bump (eq. 4); "
        "off: eq. (44) alone, the traits' sum drifts.",
        field="renorm", paper="eq. (4), (44)",
    )  # fmt: skip
    shield_radius: float = option(
        2.0, "The shielding radius in robot_sigma: the neighbours within shield_radius x "
        "robot_sigma of the shot point count as n_near (only with shielding > 0).",
        low=0, high=1e6, paper="(ours: not in the paper)", explore=(2.0, 1.0, 4.0),
        kernel_doc="`near2` = (value x robot_sigma)^2 (params.py)",
    )  # fmt: skip


READINGS: dict[str, Reading] = {
    "calibrated": Reading(),
    "literal": Reading(
        neighbours="unshot",
        reward_scale="raw",
        trait_denominator="reward",
        trait_clip=None,
        shot_form="gradient",
        shot_after_move=False,
        return_path="retrace",
    ),
}


def reading_from(spec: Mapping[str, Any]) -> Reading:
    """A Reading from a plain dict (what a sweep or the command line can hold): the fields
    given, on top of the preset named by ``"preset"`` (default "calibrated")."""
    spec = dict(spec)
    preset = spec.pop("preset", "calibrated")
    base = READINGS[check_choice("reading preset", preset, READINGS)]
    known = {f.name for f in fields(Reading)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise UsageError(
            f"reading has no field(s) {unknown}; accepted: preset, {', '.join(sorted(known))}"
        )
    return replace(base, **spec)


def trait_law(reading: Reading, eta: float) -> RelativeRewardLaw | RewardNormalisedLaw:
    """The reading's adaptation law: eq. (26) ("delta-reward") or eq. (45) ("reward")."""
    cls = RelativeRewardLaw if reading.trait_denominator == "delta-reward" else RewardNormalisedLaw
    return cls(
        eta=eta,
        tol=reading.trait_tol,
        clip=reading.trait_clip,
        skip_first=reading.skip_first_update,
        normalize=reading.renormalise,
    )
