"""Explicit identification: dynamics models that are given the environment parameters ``e``.

The paper's "Explicit Identification" baseline (§VI, Baselines) is a ground-truth model with
"access to the true underlying environment parameters at both train and test time": an oracle
upper rung of the explicit-identification ladder (``shared/reference/methods.md`` §4).

* ``"explicit"`` -- ``ExplicitIDModel``: the DR MLP (2x256) on ``[s, a, e]`` with ``e`` the true
  parameters of the query's environment (``ContextBatch.params``, ``(B, dp)``), at train and
  test time. ``e`` is standardised with the mean/std of the training split's parameters,
  weighted per transition (``fit_normalizer``); a constant parameter gets std 1, so it is
  harmless. (methods.md scales by the family's range to [0, 1]; any fixed affine map is the same
  model up to the first layer's weights -- standardising needs no ``ParameterSpace``.)
* ``"osi"`` -- ``OSIModel``: the two-stage OSI variant (Yu, Tan, Liu, Turk, RSS 2017). Stage 1
  trains ``f(s, a, e)`` on the true ``e``; stage 2 regresses ``e_hat = h(context)`` by MSE to
  the standardised ``e`` with a mean-pool encoder (``MeanEncoder``, IIDA's family); prediction
  uses ``f(s, a, e_hat)``. The two stages have disjoint parameters and stage 2's target does not
  depend on stage 1, so ``loss`` simply sums both losses and ``training.fit`` trains them
  side by side -- the same optimum as running them one after the other. The best-validation
  checkpoint is chosen on the test-time quantity, the prediction error with ``e_hat``.
  ``params`` are needed for training only; ``forward`` ignores them.

Both need datasets that carry parameters (``ContextDataset.params``); simulated families do, the
real-robot data does not (the paper reports Explicit ID as N/A there).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from iida_lite.dynamics import MIN_STD, DynamicsMLP
from iida_lite.encoder import MeanEncoder
from iida_lite.models import DynamicsModel, register_model

if TYPE_CHECKING:
    from iida_lite.context import ContextBatch, ContextDataset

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


class OSIModel(ExplicitIDModel):
    """Two-stage OSI: ``f(s, a, e)`` trained on true ``e``, ``e_hat = h(context)`` by MSE.

    ``loss(batch)`` = prediction MSE with the true ``e`` + ``id_weight`` x MSE of ``h(context)``
    to the standardised true ``e`` (see the module docstring). ``forward(s, a, context)``
    predicts with ``e_hat`` (``params`` are ignored; ``N = 0`` gives the encoder's learned
    no-context estimate).

    Args:
        dynamics: ``DynamicsMLP`` with ``in_dim = ds + da + dp``.
        identifier: ``MeanEncoder`` with ``context_dim = 2ds + da`` and ``latent_dim = dp``.
        action_dim, param_dim: ``da``, ``dp``.
        id_weight: weight of the identification loss.
    """

    name = "osi"
    uses_context = True

    def __init__(self, dynamics: DynamicsMLP, identifier: MeanEncoder, action_dim: int,
                 param_dim: int, id_weight: float = 1.0) -> None:
        super().__init__(dynamics, action_dim, param_dim)
        if identifier.context_dim != self.context_dim or identifier.latent_dim != param_dim:
            raise ValueError(f"OSI identifier needs context_dim={self.context_dim} and "
                             f"latent_dim=param_dim={param_dim}; got {identifier.context_dim}, "
                             f"{identifier.latent_dim}")
        if isinstance(id_weight, bool) or not isinstance(id_weight, int | float) or not (
                id_weight > 0):
            raise ValueError(f"id_weight must be a positive number; got {id_weight!r}")
        self.identifier = identifier
        self.id_weight = float(id_weight)

    def identify_standardized(self, context: torch.Tensor) -> torch.Tensor:
        """Raw context ``(B, N, 2ds+da)`` -> ``e_hat`` standardised ``(B, dp)``."""
        return self.identifier(self.normalizer.context(context))

    def identify(self, context: torch.Tensor) -> torch.Tensor:
        """Raw context ``(B, N, 2ds+da)`` -> ``e_hat`` in parameter units ``(B, dp)``."""
        return self.p_mean + self.p_std * self.identify_standardized(context)

    def _check_inputs(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                      params: torch.Tensor | None) -> None:
        """Shape checks of ``s``, ``a`` and ``context``; ``params`` are optional here (prediction
        uses ``e_hat``) -- ``loss`` checks them itself."""
        if params is None:  # an empty (B, 0) stand-in satisfies the base class's params check
            params = s.new_zeros((s.shape[0] if s.dim() > 0 else 0, 0))
        DynamicsModel._check_inputs(self, s, a, context, params)

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        """``(B, ds)`` normalised prediction with ``e_hat = h(context)``; ``params`` unused."""
        return self._f(s, a, self.identify_standardized(context))

    def losses(self, batch: ContextBatch) -> dict[str, torch.Tensor]:
        """``{"dynamics": MSE with true e, "identification": MSE of e_hat}`` (normalised)."""
        self._check_inputs(batch.s, batch.a, batch.context, None)
        self._check_params(batch.params, batch.s.shape[0])
        e = self.param_features(batch.params)
        y = self._f(batch.s, batch.a, e)
        dyn = torch.mean((y - self.normalizer.target(batch.s, batch.s_next)) ** 2)
        ident = torch.mean((self.identify_standardized(batch.context) - e) ** 2)
        return {"dynamics": dyn, "identification": ident}

    def loss(self, batch: ContextBatch) -> torch.Tensor:
        """Sum of the two stages' losses (scalar): see ``losses``."""
        parts = self.losses(batch)
        return parts["dynamics"] + self.id_weight * parts["identification"]


@torch.no_grad()
def osi_param_mse(model: OSIModel, dataset: ContextDataset, n_context: int, seed: int = 0,
                  batch_size: int = 1024) -> np.ndarray:
    """Per-parameter MSE of ``e_hat`` in the model's standardised units, ``(dp,)``: 1.0 is no
    better than predicting the training mean. Every transition is a query once, contexts drawn
    reproducibly under ``seed`` (as ``training.evaluate``)."""
    if not isinstance(model, OSIModel):
        raise TypeError(f"osi_param_mse needs an OSIModel; got {type(model).__name__}")
    model.check_dataset(dataset)
    was = model.training
    model.eval()
    total = torch.zeros(model.param_dim, dtype=torch.float64)
    try:
        for batch in dataset.iter_batches(batch_size, n_context, seed, str(model.device)):
            err = model.identify_standardized(batch.context) - model.param_features(batch.params)
            total += (err.double() ** 2).sum(dim=0).cpu()
    finally:
        model.train(was)
    return (total / dataset.n_transitions).numpy()


# ---------------------------------------------------------------------- builders
def _need_param_dim(name: str, param_dim: int | None) -> int:
    if param_dim is None:
        raise ValueError(f"model {name!r} needs param_dim (the number of true environment "
                         f"parameters, dataset.params.shape[1]): make_model({name!r}, "
                         "state_dim, action_dim, param_dim=...)")
    return param_dim


def _widths(hidden: Sequence[int]) -> tuple[int, ...]:
    try:
        return tuple(hidden)
    except TypeError:
        raise ValueError(f"hidden must be a sequence of positive ints; got {hidden!r}") from None


def build_explicit(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                   hidden: Sequence[int] = (256, 256)) -> ExplicitIDModel:
    """Explicit ID: ``[s, a, e] -> hidden -> ds`` (the DR MLP plus the ``dp`` true parameters)."""
    dp = _need_param_dim("explicit", param_dim)
    mlp = DynamicsMLP(state_dim + action_dim + dp, state_dim, _widths(hidden))
    return ExplicitIDModel(mlp, action_dim, dp)


def build_osi(state_dim: int, action_dim: int, param_dim: int | None = None, *,
              hidden: Sequence[int] = (256, 256), encoder_hidden: int = 256,
              id_weight: float = 1.0) -> OSIModel:
    """OSI two-stage: ``f = [s, a, e] -> hidden -> ds`` and ``h`` a mean-pool encoder
    (``context -> encoder_hidden -> dp``, mean over the points)."""
    dp = _need_param_dim("osi", param_dim)
    mlp = DynamicsMLP(state_dim + action_dim + dp, state_dim, _widths(hidden))
    enc = MeanEncoder(2 * state_dim + action_dim, dp, encoder_hidden)
    return OSIModel(mlp, enc, action_dim, dp, id_weight)


register_model("explicit", build_explicit, overwrite=True)
register_model("osi", build_osi, overwrite=True)

__all__ = ["ExplicitIDModel", "OSIModel", "build_explicit", "build_osi", "osi_param_mse"]
