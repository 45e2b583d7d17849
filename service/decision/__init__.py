"""Decision core of usv-colav (pure, no I/O): collision models, COLREGS, fitness, decide().

Public API::

    from service.decision import decide, minimize, OwnShip, Target, DecisionSettings, Decision
"""

from .decide import build_problem, decide, decides_clear, kernels_cold, validate_settings, warmup
from .optimize import minimize
from .types import (Action, Decision, DecisionSettings, Encounter, OptimizerReport, OwnShip, Role,
                    Side, Target, TargetAssessment)

__all__ = [
    "decide", "decides_clear", "build_problem", "validate_settings", "warmup", "kernels_cold", "minimize",
    "Action", "Decision", "DecisionSettings", "Encounter", "OptimizerReport", "OwnShip", "Role", "Side",
    "Target", "TargetAssessment",
]
