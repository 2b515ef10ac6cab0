"""The tracking kernel's parameters as one named record (numba reads its fields by name):
the fields the Reading's options declare (abm.options), then what the model adds.
"""

from __future__ import annotations

import numpy as np

from abm.fields import max_gradient_norm, robot_amplitude
from abm.options import schema_of
from models.tracking.reading import TABLE5, Reading

#: The record's fields beyond the Reading's own codes: the target's field (eq. 37, set per
#: mission), the robots' fields (eq. 37-38, from robot_sigma), E3's scales, the gradient
#: floors, the shielding radius squared, the shot model's f and c (eq. 46-47), the trait
#: law's rate (eq. 44) and Table 5's payoffs a11, a12, a21, a22.
MODEL_FIELDS = (
    ("tx", "f8"), ("ty", "f8"), ("tk", "f8"), ("kt", "f8"),  # target, K, 1 / (2 sigma_T^2)
    ("kr", "f8"), ("cgrad", "f8"), ("ar", "f8"),  # 1 / (2 sigma_R^2), A_R / sigma_R^2, A_R
    ("e3scale", "f8"), ("e3c", "f8"),  # 1 / g_peak or 1; E3's scale for "norm" and "field"
    ("floor_r", "f8"), ("floor_t", "f8"),  # Reading.gradient_floor x each peak gradient
    ("near2", "f8"), ("shot_f", "f8"), ("shot_c", "f8"), ("eta", "f8"),
    ("a11", "f8"), ("a12", "f8"), ("a21", "f8"), ("a22", "f8"),
)  # fmt: skip
#: The kernel's parameters: one record of this dtype (``Swarm.params``).
PARAMS = schema_of(Reading).record_dtype(MODEL_FIELDS)


def reading_params(rd: Reading, eta: float, f: float, c: float) -> np.ndarray:
    """The kernel's record (a one-element array) but the target's fields
    (:func:`set_target`): the reading's codes, the robot fields (eq. 37-38), the shot
    model's f, c and the trait law's rate eta."""
    s_r = rd.robot_sigma
    amp = robot_amplitude(s_r)
    g_peak = max_gradient_norm(amp, s_r)
    scaled = rd.reward_scale != "raw"  # E3 over one robot's peak gradient, or field A_R
    if rd.e3_form == "norm":
        e3c = amp / s_r**2 / g_peak if scaled else amp / s_r**2
    else:
        e3c = 1.0 if scaled else amp
    (a11, a12), (a21, a22) = TABLE5
    derived = {
        "kr": 1.0 / (2.0 * s_r**2), "cgrad": amp / s_r**2, "ar": amp,
        "e3scale": 1.0 / g_peak if scaled else 1.0, "e3c": e3c,
        "floor_r": rd.gradient_floor * g_peak, "near2": (rd.shield_radius * s_r) ** 2,
        "shot_f": f, "shot_c": c, "eta": eta, "a11": a11, "a12": a12, "a21": a21, "a22": a22,
    }  # fmt: skip
    return schema_of(Reading).record(rd, PARAMS, derived)


def set_target(p: np.void, x: float, y: float, k: float, sigma: float, floor: float) -> None:
    """The target's field constants (eq. 37) into record ``p``: its position, amplitude K,
    1 / (2 sigma_T^2) and the gradient floor (``floor`` x its peak gradient)."""
    p["tx"], p["ty"], p["tk"] = x, y, k
    p["kt"] = 1.0 / (2.0 * sigma**2)
    p["floor_t"] = floor * max_gradient_norm(k, sigma)
