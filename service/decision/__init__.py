"""Decision core of usv-colav (pure, no I/O): collision models, COLREGS, fitness, decide().

Public API::

    from service.decision import decide, minimize, OwnShip, Target, DecisionSettings, Decision
"""

from .decide import build_problem, decide, decide_unless_remembered, kernels_cold, validate_settings, warmup
from .optimize import minimize
from .types import (Action, Decision, DecisionSettings, Encounter, OptimizerReport, OwnShip, Role,
                    Side, Target, TargetAssessment)

__all__ = [
    "decide", "decide_unless_remembered", "build_problem", "validate_settings", "warmup", "kernels_cold",
    "minimize",
    "Action", "Decision", "DecisionSettings", "Encounter", "OptimizerReport", "OwnShip", "Role", "Side",
    "Target", "TargetAssessment",
]
