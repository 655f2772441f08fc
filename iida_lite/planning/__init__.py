"""Planning: CEM in torch (``cem``), and choosing slides with it through a model's prediction
or through the simulator (``plan_with_model``, ``plan_with_simulator``) inside an object's
feasible actions (``VelocityBox``)."""

from __future__ import annotations

from iida_lite.planning.cem import CEMConfig, NoFiniteCostError, cem
from iida_lite.planning.slides import (
    PlannerConfig,
    Plans,
    VelocityBox,
    action_prior,
    plan_with_model,
    plan_with_simulator,
    predict_ends,
)

__all__ = ["CEMConfig", "NoFiniteCostError", "PlannerConfig", "Plans", "VelocityBox",
           "action_prior", "cem", "plan_with_model", "plan_with_simulator", "predict_ends"]
