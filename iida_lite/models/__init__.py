"""Models: the dynamics network f_theta, the context encoders g_phi, IIDA and the baselines.

``make_model(name, state_dim, action_dim, param_dim=None, **fields)`` builds any method of
Table I by name (``MODEL_REGISTRY``); paper §IV (IIDA, DR) and §V (explicit ID, iMAML).
"""

from __future__ import annotations

from iida_lite.models.dynamics import DynamicsMLP, DynamicsModel, Normalizer
from iida_lite.models.encoders import ContextEncoder, LSTMEncoder, MeanEncoder, TransformerEncoder
from iida_lite.models.explicit import ExplicitIDModel
from iida_lite.models.iida import DRModel, IIDAModel
from iida_lite.models.imaml import IMAMLConfig, IMAMLModel, conjugate_gradient, inner_adapt
from iida_lite.models.registry import MODEL_REGISTRY, make_model, model_fields, register_model

__all__ = [
    "ContextEncoder",
    "DRModel",
    "DynamicsMLP",
    "DynamicsModel",
    "ExplicitIDModel",
    "IIDAModel",
    "IMAMLConfig",
    "IMAMLModel",
    "LSTMEncoder",
    "MODEL_REGISTRY",
    "MeanEncoder",
    "Normalizer",
    "TransformerEncoder",
    "conjugate_gradient",
    "inner_adapt",
    "make_model",
    "model_fields",
    "register_model",
]
