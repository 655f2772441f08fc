"""Explicit identification: dynamics models that are given the environment parameters ``e``.

The paper's "Explicit Identification" baseline (§VI, Baselines) is a ground-truth model with
"access to the true underlying environment parameters at both train and test time": an oracle
upper bound for what knowing the environment can give a dynamics model.

* ``"explicit"`` -- ``ExplicitIDModel``: the DR MLP (2x256) on ``[s, a, e]`` with ``e`` the true
  parameters of the query's environment (``ContextBatch.params``, ``(B, dp)``), at train and
  test time. ``e`` is standardised with the mean/std of the training split's parameters,
  weighted per transition (``fit_normalizer``); a constant parameter gets std 1, so it is
  harmless. (Scaling by the family's range to [0, 1] instead would be the same model up to the
  first layer's weights -- standardising needs no ``ParameterSpace``.)
It needs datasets that carry parameters (``ContextDataset.params``); simulated families do, the
real-robot data does not (the paper reports Explicit ID as N/A there).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from iida_lite.checks import widths
from iida_lite.models.dynamics import MIN_STD, DynamicsMLP, DynamicsModel

if TYPE_CHECKING:
    from iida_lite.data.context import ContextDataset

_FIX = ("build the dataset with ContextDataset.from_arrays(..., params=..., param_names=...) "
        "(simulated families carry their true parameters; real-robot data has none)")


class ExplicitIDModel(DynamicsModel):
    """Oracle Explicit ID: ``f_theta(s, a, e)`` with the true parameters ``e``.

    Buffers (saved in the ``state_dict``): ``p_mean``, ``p_std`` ``(dp,)`` -- statistics of the
    training parameters, in parameter units (identity until ``fit_normalizer``).

    Args:
        dynamics: ``DynamicsMLP`` with ``in_dim = ds + da + dp`` and ``out_dim = ds``.
        action_dim, param_dim: ``da`` and ``dp``.
    """

    name = "explicit"
    needs_params = True

    def __init__(self, dynamics: DynamicsMLP, action_dim: int, param_dim: int) -> None:
        ds = dynamics.out_dim
        if dynamics.in_dim != ds + action_dim + param_dim:
            raise ValueError(f"Explicit-ID dynamics needs in_dim = state_dim + action_dim + "
                             f"param_dim = {ds + action_dim + param_dim}; got {dynamics.in_dim}")
        super().__init__(ds, action_dim, param_dim)
        self.dynamics = dynamics
        self.register_buffer("p_mean", torch.zeros(param_dim))
        self.register_buffer("p_std", torch.ones(param_dim))

    # ------------------------------------------------------------------ checks
    def check_dataset(self, dataset: ContextDataset, what: str = "dataset") -> None:
        if dataset.params is None:
            raise ValueError(f"model {self.name!r} needs the true environment parameters but "
                             f"{what} has none (dataset.params is None); {_FIX}")
        super().check_dataset(dataset, what)

    def _check_params(self, params: torch.Tensor | None, b: int) -> None:
        if params is None:
            raise ValueError(f"model {self.name!r} needs batch.params, the true parameters "
                             f"(B, {self.param_dim}) of each query's environment, but got None; "
                             f"{_FIX}")
        if params.dim() != 2 or params.shape != (b, self.param_dim):
            raise ValueError(f"params must have shape ({b}, {self.param_dim}); got "
                             f"{tuple(params.shape)}")

    def _check_inputs(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                      params: torch.Tensor | None) -> None:
        if s.dim() == 2:
            self._check_params(params, s.shape[0])
        super()._check_inputs(s, a, context, params)

    # ------------------------------------------------------------------ normalisation
    @torch.no_grad()
    def fit_normalizer(self, dataset: ContextDataset) -> None:
        """Fit the state/action/target statistics and the parameter mean/std (per transition:
        each environment weighs as many times as it has transitions)."""
        super().fit_normalizer(dataset)
        p = np.asarray(dataset.params, dtype=np.float64)[dataset.env_ids]
        mean, std = p.mean(axis=0), p.std(axis=0)
        std = np.where(std < MIN_STD, 1.0, std)
        self.p_mean.copy_(torch.as_tensor(mean, dtype=self.p_mean.dtype))
        self.p_std.copy_(torch.as_tensor(std, dtype=self.p_std.dtype))

    def param_features(self, params: torch.Tensor) -> torch.Tensor:
        """``(B, dp)`` true parameters -> standardised ``(B, dp)`` (the network's ``e`` input)."""
        return (params.to(self.p_mean.dtype) - self.p_mean) / self.p_std

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        self._check_params(params, s.shape[0])
        return self._f(s, a, self.param_features(params))

    def _f(self, s: torch.Tensor, a: torch.Tensor, e_std: torch.Tensor) -> torch.Tensor:
        n = self.normalizer
        return self.dynamics(torch.cat([n.states(s), n.actions(a), e_std], dim=-1))


# ---------------------------------------------------------------------- builders
def _need_param_dim(name: str, param_dim: int | None) -> int:
    if param_dim is None:
        raise ValueError(f"model {name!r} needs param_dim (the number of true environment "
                         f"parameters, dataset.params.shape[1]): make_model({name!r}, "
                         "state_dim, action_dim, param_dim=...)")
    return param_dim


def build_explicit(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                   hidden: Sequence[int] = (256, 256)) -> ExplicitIDModel:
    """Explicit ID: ``[s, a, e] -> hidden -> ds`` (the DR MLP plus the ``dp`` true parameters)."""
    dp = _need_param_dim("explicit", param_dim)
    mlp = DynamicsMLP(state_dim + action_dim + dp, state_dim, widths("hidden", hidden))
    return ExplicitIDModel(mlp, action_dim, dp)

__all__ = ["ExplicitIDModel", "build_explicit"]
