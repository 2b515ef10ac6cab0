"""A framework for agent-based models of robot swarms driven by personality traits.

Built on Mesa. Implements the building blocks of Givigi & Schwartz, "Swarm Robot Systems
Based on the Evolution of Personality Traits": the personality agent, adaptation laws and
choice rules as objects, standard trait reporters, matrix-game tools, a generic browser
page (``abm.pages``), and the machinery to run, sweep and report; for speed, the array layer
(``SwarmArrays``, ``SwarmRow``, ``ArrayCollector``; compiled helpers in ``abm.core.kernels``).
docs/writing-a-scenario.md shows how a scenario composes them, and how to make it fast.
"""

from abm.core import exits as _exits  # noqa: F401  (first: Ctrl+C while `abm` starts)
from abm.core.agent import PersonalityAgent
from abm.core.arrays import SwarmArrays, SwarmRow
from abm.core.choice import (
    BoltzmannRule,
    LogisticRule,
    as_distribution,
    boltzmann_choice,
    boltzmann_probabilities,
    sample_index,
    two_action_probability,
)
from abm.core.collect import ArrayCollector
from abm.core.games import (
    ZeroSumSolution,
    best_response_col,
    best_response_row,
    col_regret,
    exploitability,
    row_regret,
    solve_zero_sum,
)
from abm.core.laws import (
    AdaptationLaw,
    DriftLaw,
    RelativeRewardLaw,
    RewardNormalisedLaw,
    RewardStepLaw,
)
from abm.core.model import ScenarioModel
from abm.core.reporters import trait_agent_reporters, trait_model_reporters, trait_reporters
from abm.core.traits import (
    adapt_traits,
    delta_over_reward_step,
    fictitious_play_drift,
    normalize_traits,
    pseudo_inverse_reward,
    relative_reward_step,
    right_pseudo_inverse,
    trait_update,
)

# isort: split
# The modules that importing abm made attributes of the package before the core moved to
# abm.core, under their old names (each is the core module itself; docs/layers.md).
from abm import (  # noqa: F401
    agent,
    arrays,
    atomic,
    choice,
    collect,
    errors,
    exits,
    fixedmath,
    games,
    laws,
    mesa_compat,
    model,
    reporters,
    traits,
    validation,
)

__all__ = [
    "AdaptationLaw",
    "ArrayCollector",
    "BoltzmannRule",
    "DriftLaw",
    "LogisticRule",
    "PersonalityAgent",
    "RelativeRewardLaw",
    "RewardNormalisedLaw",
    "RewardStepLaw",
    "ScenarioModel",
    "SwarmArrays",
    "SwarmRow",
    "ZeroSumSolution",
    "adapt_traits",
    "as_distribution",
    "best_response_col",
    "best_response_row",
    "boltzmann_choice",
    "boltzmann_probabilities",
    "col_regret",
    "delta_over_reward_step",
    "exploitability",
    "fictitious_play_drift",
    "normalize_traits",
    "pseudo_inverse_reward",
    "relative_reward_step",
    "right_pseudo_inverse",
    "row_regret",
    "sample_index",
    "solve_zero_sum",
    "trait_agent_reporters",
    "trait_model_reporters",
    "trait_reporters",
    "trait_update",
    "two_action_probability",
]
