"""Scenario 2's open choices in Algorithm 3, each declared once (abm.options): whom a robot
plays against, the order of the moves and whether traits carry across games.

The model takes them as keyword parameters; their checks, the kernel's record fields and
codes, the explore space and the docs table (docs/scenarios/leaving-room-options.md) are
made from these declarations.
"""

from dataclasses import dataclass

from abm.options import ModelOptions, either, flag, option
from models.leaving_room.kernel import CONFLICT_CODES


@dataclass(frozen=True)
class RoomReading(ModelOptions):
    """The leaving-room model's reading of the gaps in Algorithm 3 (docs/paper-notes.md,
    Scenario 2)."""

    #: The explored options in the order they joined the explore space (append only).
    EXPLORE_ORDER = ("carry_traits", "moves", "conflict")

    carry_traits: bool = flag(
        True, "True carries the traits from game to game; False resets them every game.",
        field="carry", paper="sec. 4.4 (100 games in a row)",
    )  # fmt: skip
    conflict: str = option(
        "all",
        'Whom a robot learns from: "all" other robots in the room (line 11, literal), only '
        'those it is "colliding" with (their one-second moves would overlap), or "pairs": '
        "like colliding, and a robot in no such pair walks without a game (line 8 per pair).",
        choices=tuple(CONFLICT_CODES), kernel=CONFLICT_CODES, paper="Algorithm 3, lines 7-14",
        explore=tuple(CONFLICT_CODES),
    )  # fmt: skip
    moves: str = either(
        "sequential", "simultaneous",
        '"sequential": robots 1, 2, 3 play and move in turn, each seeing the moves before it; '
        '"simultaneous": all decide on the second\'s start positions, then all walks at once.',
        field="simultaneous", paper="Algorithm 3, lines 6 and 18",
    )  # fmt: skip
