"""Scenario 1's open choices in Algorithm 2, each declared once (abm.options): the learning
rate, the order of the updates and the trait->strategy mappings.

The model takes them as keyword parameters (``eta``, ``update_order``, ``mapping_a`` and
``mapping_b``); their checks, the explore space and the docs table
(docs/scenarios/zero-sum-options.md) are made from these declarations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from abm.options import ModelOptions, either, option


@dataclass(frozen=True)
class ZeroSumReading(ModelOptions):
    """The zero-sum model's reading of Algorithm 2's gaps (docs/paper-notes.md, Scenario 1)."""

    #: The explored options in the order they joined the explore space (append only).
    EXPLORE_ORDER = ("mappings", "update_order", "eta")

    eta: float = option(
        0.1,
        "Learning rate of line 12, gamma += eta (E - gamma): 0.1 in the paper; 1 gives classic "
        "fictitious play.",
        low=0, high=1, low_inclusive=False, paper="eq. (5); sec. 4.2 (eta = 0.1)",
        kernel_doc="`play`'s `eta` argument (and the model's DriftLaw)",
        explore=(0.05, 0.1, 0.3, 1.0), explore_default_first=False,
    )  # fmt: skip
    update_order: str = either(
        "paper", "beliefs-first",
        '"paper": the traits are updated before the empirical frequencies (Algorithm 2, '
        'lines 12-14, as printed); "beliefs-first": this round\'s actions are folded into the '
        "frequencies first, as classic fictitious play does.",
        paper="Algorithm 2, lines 12-14",
        kernel_doc="`play`'s `beliefs_first` argument: value == 'beliefs-first'",
    )  # fmt: skip
    mappings: str = option(
        "paper",
        'Both players\' trait->strategy matrices A (eq. 13): "paper", eq. (18) and (19) (only '
        'for the paper\'s game), or "identity", classic fictitious play. One choice of the '
        "explore space for the model's two parameters mapping_a and mapping_b (each also "
        "takes its own matrix; None: paper for the paper's game, identity otherwise).",
        choices=("paper", "identity"), paper="eq. (13), (18), (19)",
        kernel_doc="the model's mapping_a and mapping_b (each player's arrays)",
        explore=("paper", "identity"),
    )  # fmt: skip


def reading_params(reading: dict[str, Any]) -> dict[str, Any]:
    """A reading (option -> value, any subset) as the model's keyword parameters: ``mappings``
    goes to both ``mapping_a`` and ``mapping_b``, the rest as they are."""
    params = dict(reading)
    if "mappings" in params:
        m = params.pop("mappings")
        params.update(mapping_a=m, mapping_b=m)
    return params
