"""The dynamics model f_theta and the normaliser shared by every model.

``DynamicsMLP`` is the paper's predictor: a ReLU MLP with two hidden layers of 256 and a linear
output. IIDA feeds it ``[s, a, z]``, DR ``[s, a]``, Explicit ID ``[s, a, e]``.

Target choice (differs from the paper's code, on purpose): the network predicts the
**normalised change** ``(s' - s - mean_delta) / std_delta`` instead of the absolute next state.
Most of ``s'`` is ``s`` itself; asking an MLP to copy ``s`` through two ReLU layers wastes
capacity and makes the loss badly conditioned when state dimensions have different scales.
Predicting the standardised delta gives every output dimension unit variance. The original code
predicted absolute ``s'`` with no normalisation at all. Predictions are always mapped back to
original units (``s + mean_delta + std_delta * y``), so reported errors are comparable with the
paper's tables.

Inputs are standardised with statistics of the *training* transitions: ``s`` and ``a`` with
their own mean and std; a context point ``[s_i, a_i, s'_i]`` with the state statistics for both
``s_i`` and ``s'_i`` and the action statistics for ``a_i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from iida_lite.checks import positive_int
from iida_lite.data.context import ContextBatch, ContextDataset

#: a standard deviation below this is treated as a constant dimension and replaced by 1
MIN_STD = 1e-6


class DynamicsMLP(nn.Module):
    """ReLU MLP with a linear output: ``(B, in_dim) -> (B, out_dim)``.

    Args:
        in_dim: input width (``ds + da`` plus latent or parameter width).
        out_dim: output width (``ds``).
        hidden: hidden layer widths; the paper uses ``(256, 256)``.
    """

    def __init__(self, in_dim: int, out_dim: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__()
        in_dim, out_dim = positive_int("in_dim", in_dim), positive_int("out_dim", out_dim)
        hidden = tuple(positive_int(f"hidden[{i}]", h) for i, h in enumerate(hidden))
        self.in_dim, self.out_dim, self.hidden = in_dim, out_dim, hidden
        layers: list[nn.Module] = []
        width = in_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, out_dim))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x (B, in_dim)`` -> ``(B, out_dim)``."""
        return self.net(x)


def _mean_std(x: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    x = np.asarray(x, dtype=np.float64)
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    std = np.where(std < MIN_STD, 1.0, std)
    return (torch.as_tensor(mean, dtype=torch.float32),
            torch.as_tensor(std, dtype=torch.float32))


class Normalizer(nn.Module):
    """Per-dimension standardisation of states, actions and the target delta ``s' - s``.

    Buffers (saved in the model's ``state_dict``; identity until ``fit`` is called):
        s_mean, s_std: ``(ds,)`` state statistics, in state units.
        a_mean, a_std: ``(da,)`` action statistics.
        d_mean, d_std: ``(ds,)`` statistics of the delta ``s' - s``.
        fitted: scalar bool tensor.

    A standard deviation below ``MIN_STD`` (a constant dimension) is replaced by 1.
    """

    def __init__(self, state_dim: int, action_dim: int) -> None:
        super().__init__()
        self.state_dim, self.action_dim = state_dim, action_dim
        for name, dim in (("s", state_dim), ("a", action_dim), ("d", state_dim)):
            self.register_buffer(f"{name}_mean", torch.zeros(dim))
            self.register_buffer(f"{name}_std", torch.ones(dim))
        self.register_buffer("fitted", torch.tensor(False))

    @property
    def is_fitted(self) -> bool:
        return bool(self.fitted)

    @torch.no_grad()
    def fit(self, dataset: ContextDataset) -> Normalizer:
        """Set the statistics from all transitions of ``dataset`` (use the training split)."""
        if dataset.state_dim != self.state_dim or dataset.action_dim != self.action_dim:
            raise ValueError(f"normaliser is for state_dim={self.state_dim}, action_dim="
                             f"{self.action_dim}; dataset has state_dim={dataset.state_dim}, "
                             f"action_dim={dataset.action_dim}")
        stats = {"s": _mean_std(dataset.states), "a": _mean_std(dataset.actions),
                 "d": _mean_std(dataset.next_states.astype(np.float64) - dataset.states)}
        for name, (mean, std) in stats.items():
            getattr(self, f"{name}_mean").copy_(mean)
            getattr(self, f"{name}_std").copy_(std)
        self.fitted.fill_(True)
        return self

    def states(self, s: torch.Tensor) -> torch.Tensor:
        """``(..., ds)`` states -> standardised."""
        return (s - self.s_mean) / self.s_std

    def actions(self, a: torch.Tensor) -> torch.Tensor:
        """``(..., da)`` actions -> standardised."""
        return (a - self.a_mean) / self.a_std

    def context(self, context: torch.Tensor) -> torch.Tensor:
        """``(B, N, 2ds+da)`` raw points ``[s, a, s']`` -> standardised points, same shape."""
        # one pass with the three blocks' statistics side by side: the same arithmetic per
        # entry as standardising the slices apart, without slicing and concatenating
        mean = torch.cat([self.s_mean, self.a_mean, self.s_mean])
        std = torch.cat([self.s_std, self.a_std, self.s_std])
        return (context - mean) / std

    def target(self, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
        """Training target: standardised delta ``(s' - s - d_mean) / d_std``, ``(B, ds)``."""
        return (s_next - s - self.d_mean) / self.d_std

    def next_state(self, s: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Invert ``target``: network output ``y (B, ds)`` -> ``s'`` in original units."""
        return s + self.d_mean + self.d_std * y


class DynamicsModel(nn.Module):
    """Base class of every model: normalisation, shape checks, loss and prediction.

    Subclasses implement ``normalized_output(s, a, context, params)``: the network output in
    normalised target space (standardised ``s' - s``, see ``Normalizer``), ``(B, ds)``.
    """

    name: str = "model"
    uses_context: bool = False
    needs_params: bool = False

    def __init__(self, state_dim: int, action_dim: int, param_dim: int | None = None) -> None:
        super().__init__()
        self.state_dim, self.action_dim, self.param_dim = state_dim, action_dim, param_dim
        self.normalizer = Normalizer(state_dim, action_dim)
        self.spec: dict[str, Any] | None = None

    # ------------------------------------------------------------------ facts
    @property
    def context_dim(self) -> int:
        """Width of a context point ``[s, a, s']``: ``2 * ds + da``."""
        return 2 * self.state_dim + self.action_dim

    @property
    def device(self) -> torch.device:
        return self.normalizer.s_mean.device

    def check_dataset(self, dataset: ContextDataset, what: str = "dataset") -> None:
        """Raise ``ValueError`` unless ``dataset`` has this model's dims (and params if needed)."""
        if dataset.state_dim != self.state_dim or dataset.action_dim != self.action_dim:
            raise ValueError(f"{what} has state_dim={dataset.state_dim}, action_dim="
                             f"{dataset.action_dim} but model {self.name!r} was built for "
                             f"state_dim={self.state_dim}, action_dim={self.action_dim}")
        if self.needs_params:
            if dataset.params is None:
                raise ValueError(f"model {self.name!r} needs the true environment parameters "
                                 f"but {what} has none")
            if self.param_dim is not None and dataset.params.shape[1] != self.param_dim:
                raise ValueError(f"{what} has {dataset.params.shape[1]} parameters; model "
                                 f"{self.name!r} was built for param_dim={self.param_dim}")

    def fit_normalizer(self, dataset: ContextDataset) -> None:
        """Fit the normaliser's statistics on ``dataset`` (the training split only)."""
        self.check_dataset(dataset, "the normaliser's dataset")
        self.normalizer.fit(dataset)

    # ------------------------------------------------------------------ computation
    def _check_inputs(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                      params: torch.Tensor | None) -> None:
        if s.dim() != 2 or s.shape[1] != self.state_dim:
            raise ValueError(f"s must have shape (B, {self.state_dim}); got {tuple(s.shape)}")
        b = s.shape[0]
        if a.shape != (b, self.action_dim):
            raise ValueError(f"a must have shape ({b}, {self.action_dim}); got "
                             f"{tuple(a.shape)}")
        if self.uses_context:
            if context is None:
                raise ValueError(f"model {self.name!r} needs a context tensor (B, N, "
                                 f"{self.context_dim}); N may be 0")
            if context.dim() != 3 or context.shape[0] != b or context.shape[2] != self.context_dim:
                raise ValueError(f"context must have shape ({b}, N, {self.context_dim}); got "
                                 f"{tuple(context.shape)}")
        if self.needs_params and (params is None or params.shape[0] != b):
            got = None if params is None else tuple(params.shape)
            raise ValueError(f"model {self.name!r} needs params of shape ({b}, dp); got {got}")

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        """Network output in normalised target space, ``(B, ds)``; see the class docstring."""
        raise NotImplementedError

    def forward(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None = None,
                params: torch.Tensor | None = None) -> torch.Tensor:
        """Predict next states.

        Args:
            s: ``(B, ds)`` states, original units.
            a: ``(B, da)`` actions.
            context: ``(B, N, 2ds+da)`` raw context points (ignored by context-free models).
            params: ``(B, dp)`` true parameters (only for models with ``needs_params``).

        Returns:
            ``(B, ds)`` predicted ``s'`` in original units.
        """
        self._check_inputs(s, a, context, params)
        return self.normalizer.next_state(s, self.normalized_output(s, a, context, params))

    def loss(self, batch: ContextBatch) -> torch.Tensor:
        """Mean squared error in normalised target space (scalar; the training objective)."""
        self._check_inputs(batch.s, batch.a, batch.context, batch.params)
        y = self.normalized_output(batch.s, batch.a, batch.context, batch.params)
        return torch.mean((y - self.normalizer.target(batch.s, batch.s_next)) ** 2)

    def predict_candidates(self, s: torch.Tensor, actions: torch.Tensor, context: torch.Tensor,
                           params: torch.Tensor | None = None) -> torch.Tensor:
        """Predicted ``s'`` of ``P`` candidate actions per state, for planning: ``s (G, ds)``,
        ``actions (G, P, da)``, each state's ``context (G, N, 2ds+da)`` (and ``params (G, dp)``)
        -> ``(G, P, ds)``, original units, eval mode, no gradients. The candidates of one state
        share its context, so models whose context step is costly (iMAML's adaptation) override
        this to do it once per state; the default repeats it and calls ``predict``."""
        g, p = actions.shape[:2]

        def rep(t: torch.Tensor) -> torch.Tensor:  # (G, ...) -> (G * P, ...), state-major
            return t[:, None].expand(g, p, *t.shape[1:]).reshape(g * p, *t.shape[1:])

        batch = ContextBatch(s=rep(s), a=actions.reshape(g * p, -1), s_next=rep(s),
                             context=rep(context),
                             env_ids=torch.zeros(g * p, dtype=torch.int64, device=s.device),
                             params=None if params is None else rep(params))
        return self.predict(batch).reshape(g, p, -1)

    def predict(self, batch: ContextBatch) -> torch.Tensor:
        """``(B, ds)`` predicted ``s'`` in original units, in eval mode (no dropout) without
        gradients; the previous train/eval mode is restored."""
        was_training = self.training
        self.eval()
        try:
            with torch.no_grad():
                return self(batch.s, batch.a, batch.context, batch.params)
        finally:
            self.train(was_training)
