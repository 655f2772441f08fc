"""iMAML (Rajeswaran, Finn, Kakade, Levine, NeurIPS 2019) for dynamics regression, with
``torch.func`` only (no meta-learning library).

Every query transition is one *task*: its ``N`` context points (same environment) are the
support set, the query transition itself is the query set. For task ``b``

* inner problem: ``phi*_b = argmin_phi L_ctx,b(phi) + (lam / 2) ||phi - theta||^2``, solved
  approximately with ``inner_steps`` gradient steps from ``theta`` (the proximal term is in
  **every** step, so the iterate heads for the point where the implicit gradient is exact);
* meta-gradient by implicit differentiation:
  ``g_b = (I + H_b / lam)^-1 grad L_query,b(phi*_b)`` with ``H_b = hess L_ctx,b(phi*_b)``,
  solved by conjugate gradient (``cg_steps`` iterations from ``x0 = 0``) with Hessian-vector
  products only (forward-over-reverse ``jvp(grad(L_ctx))``);
* outer update: Adam on the mean of ``g_b`` over the batch (``training.fit``, unchanged).

The tasks of a batch are vectorised with ``torch.func.vmap``: per-task parameter copies are
stacked on a leading task axis ``T``. ``IMAMLModel.loss`` is the mean query MSE at ``phi*``;
``phi*`` comes out of ``ImplicitAdaptation`` (a ``torch.autograd.Function``) whose forward runs
the inner loop without a graph and whose backward maps ``dL/dphi*_b`` to
``(I + H_b / lam)^-1 dL/dphi*_b`` and sums over tasks onto ``theta``. So ``loss.backward()``
gives the iMAML meta-gradient and memory does not grow with ``inner_steps``.

Losses are MSEs in the normalised target space of ``iida_lite.models.dynamics`` (as every model's
training loss): inputs ``[s, a]`` standardised, target the standardised delta ``s' - s``.

Settings: the paper reports a 2x512 MLP, outer LR 2.5e-3, inner LR 1e-3 and 16 inner steps,
but neither lam nor the CG steps; ``lam = 2.0`` and ``cg_steps = 5`` are our defaults (the
iMAML paper's Omniglot values). Train with ``TrainConfig(lr=2.5e-3)`` for the paper's outer LR.
Note: at inner LR 1e-3 the 16 steps are far from solving the inner problem (the proximal pull is
only ``1 - 16 * lr * lam ~ 3%``), so the implicit gradient is an approximation there, as it was
for the paper's baseline; the verification tests solve the inner problem tightly.

Differences from the authors' ``imaml_dev``: it runs plain SGD on the support loss and then one
step on the proximal term alone, and its CG operator ``2v + Hv / 12`` (cg_damping 1, lam_damping
10) is far more damped than ``I + H / lam``; here ``A v = (1 + cg_damping) v + H v / lam``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch.func import functional_call, grad, jvp, vmap

from iida_lite.checks import is_int as _is_int
from iida_lite.checks import is_num as _is_num
from iida_lite.checks import widths
from iida_lite.models.dynamics import DynamicsMLP, DynamicsModel

Params = dict[str, torch.Tensor]
#: ``loss_fn(params, x, y) -> scalar`` for ONE task: ``x (N, in)``, ``y (N, out)``
TaskLoss = Callable[[Params, torch.Tensor, torch.Tensor], torch.Tensor]



# ---------------------------------------------------------------------- pytree helpers
def _tdot(a: Params, b: Params) -> torch.Tensor:
    """Inner product of two parameter dicts (one task): 0-d tensor."""
    return sum((a[k] * b[k]).sum() for k in a)


def _tree_map(fn: Callable[..., torch.Tensor], *trees: Any) -> Any:
    """Map over matching dict/tuple/list/tensor structures."""
    first = trees[0]
    if isinstance(first, torch.Tensor):
        return fn(*trees)
    if isinstance(first, dict):
        return {k: _tree_map(fn, *(t[k] for t in trees)) for k in first}
    if isinstance(first, tuple | list):
        return type(first)(_tree_map(fn, *items) for items in zip(*trees, strict=True))
    raise TypeError(f"cannot map over {type(first).__name__}")


def map_tasks(fn: Callable[..., Any], shared: Sequence[Any], per_task: Sequence[Any],
              vectorize: bool = True) -> Any:
    """Apply ``fn(*shared, *task_args)`` to every task.

    Args:
        fn: a function of ONE task (tensors without the task axis).
        shared: arguments common to all tasks (e.g. ``theta``), passed unchanged.
        per_task: pytrees of tensors with a leading task axis ``T``.
        vectorize: ``True`` -> ``torch.func.vmap``; ``False`` -> a Python loop over tasks,
            results stacked (same numbers, for benchmarks and debugging).

    Returns:
        ``fn``'s output pytree with a leading task axis ``T``.
    """
    if vectorize:
        in_dims = (None,) * len(shared) + (0,) * len(per_task)
        return vmap(fn, in_dims=in_dims, randomness="error")(*shared, *per_task)
    n = _tree_leaves(per_task[0])[0].shape[0]
    outs = [fn(*shared, *_tree_map(lambda t, i=i: t[i], tuple(per_task))) for i in range(n)]
    return _tree_map(lambda *xs: torch.stack(xs), *outs)


def _tree_leaves(tree: Any) -> list[torch.Tensor]:
    if isinstance(tree, torch.Tensor):
        return [tree]
    if isinstance(tree, dict):
        return [x for v in tree.values() for x in _tree_leaves(v)]
    return [x for v in tree for x in _tree_leaves(v)]


# ---------------------------------------------------------------------- the algorithm (1 task)
def inner_adapt(loss_fn: TaskLoss, theta: Params, x: torch.Tensor, y: torch.Tensor, *,
                lam: float, steps: int, lr: float,
                return_path: bool = False) -> Params | list[Params]:
    """Approximately solve ``argmin_phi loss_fn(phi, x, y) + lam/2 ||phi - theta||^2``.

    ``steps`` plain gradient steps from ``phi = theta``; the gradient
    of the proximal term, ``lam (phi - theta)``, is added in every step. One task, no graph is
    kept (pure ``torch.func.grad``); vmappable over tasks.

    Args:
        loss_fn: task loss ``(params, x, y) -> scalar``.
        theta: meta-parameters (dict of tensors).
        x, y: the task's support inputs ``(N, in)`` and targets ``(N, out)``.
        return_path: return ``[phi_0 = theta, phi_1, ..., phi_steps]`` instead of the last.
    """
    grad_fn = grad(loss_fn)
    phi = dict(theta)
    path = [phi]
    keep, pull = 1.0 - lr * lam, lr * lam
    for _ in range(steps):
        g = grad_fn(phi, x, y)
        # phi - lr (g + lam (phi - theta)), written with fewer full-size temporaries
        phi = {k: torch.add(phi[k] * keep, g[k], alpha=-lr) + pull * theta[k] for k in phi}
        if return_path:
            path.append(phi)
    return path if return_path else phi


def hessian_vector_product(loss_fn: TaskLoss, phi: Params, v: Params, x: torch.Tensor,
                           y: torch.Tensor) -> Params:
    """``H v`` with ``H = hess_phi loss_fn(phi, x, y)`` by forward-over-reverse
    (``jvp(grad(loss_fn))``); one task, ``v`` shaped like ``phi``."""
    grad_fn = grad(loss_fn)
    return jvp(lambda p: grad_fn(p, x, y), (phi,), (v,))[1]


def conjugate_gradient(matvec: Callable[[Params], Params], b: Params, steps: int
                       ) -> tuple[Params, dict[str, torch.Tensor]]:
    """Solve ``A x = b`` for one task by ``steps`` CG iterations from ``x0 = 0``.

    Written without data-dependent Python control flow so it can be vmapped over tasks: a task
    stops (its later updates are masked to zero) when its residual reaches machine precision or
    when it meets non-positive curvature ``p^T A p <= 0`` (A is then not SPD along ``p``; the
    iterate so far is kept). If that happens at the very first iteration the result is ``b``
    itself (the identity solve, i.e. the first-order meta-gradient), as in Newton-CG.

    Returns:
        ``(x, info)``; ``info`` has 0-d tensors ``iterations`` (CG updates done),
        ``negative_curvature`` (bool) and ``rel_residual`` (``||b - A x|| / ||b||`` estimate).
    """
    x = {k: torch.zeros_like(v) for k, v in b.items()}
    r = dict(b)
    p = dict(b)
    rr = _tdot(r, r)
    bb = rr
    tol = (torch.finfo(rr.dtype).eps ** 2) * bb
    active = torch.ones((), dtype=torch.bool, device=rr.device)
    neg = torch.zeros((), dtype=torch.bool, device=rr.device)
    first_fail = torch.zeros((), dtype=torch.bool, device=rr.device)
    iters = torch.zeros((), dtype=torch.int64, device=rr.device)
    for _ in range(steps):
        ap = matvec(p)
        pap = _tdot(p, ap)
        bad = active & ~(pap > 0)
        neg = neg | bad
        first_fail = first_fail | (bad & (iters == 0))
        ok = active & (pap > 0) & (rr > tol)
        alpha = torch.where(ok, rr / torch.where(ok, pap, torch.ones_like(pap)),
                            torch.zeros_like(pap))
        x = {k: x[k] + alpha * p[k] for k in x}
        r = {k: r[k] - alpha * ap[k] for k in r}
        rr_new = _tdot(r, r)
        beta = torch.where(ok, rr_new / torch.where(ok, rr, torch.ones_like(rr)),
                           torch.zeros_like(rr))
        p = {k: r[k] + beta * p[k] for k in p}
        rr = torch.where(ok, rr_new, rr)
        iters = iters + ok.long()
        active = ok
    x = {k: torch.where(first_fail, b[k], x[k]) for k in x}
    rel = torch.where(bb > 0, (rr / torch.where(bb > 0, bb, torch.ones_like(bb))).sqrt(),
                      torch.zeros_like(bb))
    rel = torch.where(first_fail, torch.full_like(rel, float("nan")), rel)
    return x, {"iterations": iters, "negative_curvature": neg, "rel_residual": rel}


def implicit_meta_gradient(loss_fn: TaskLoss, phi: Params, x: torch.Tensor, y: torch.Tensor,
                           g: Params, *, lam: float, cg_steps: int, cg_damping: float = 0.0
                           ) -> tuple[Params, dict[str, torch.Tensor]]:
    """One task's implicit meta-gradient ``(I (1 + cg_damping) + H / lam)^-1 g`` by CG.

    Args:
        loss_fn: the support (inner) loss; ``H`` is its Hessian at ``phi`` (the adapted
            parameters -- the proximal term contributes the identity).
        x, y: the task's support set.
        g: ``grad_phi L_query(phi)`` (or any incoming gradient), shaped like ``phi``.
    """
    def matvec(v: Params) -> Params:
        hv = hessian_vector_product(loss_fn, phi, v, x, y)
        return {k: (1.0 + cg_damping) * v[k] + hv[k] / lam for k in v}

    return conjugate_gradient(matvec, g, cg_steps)


# ---------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class IMAMLConfig:
    """iMAML settings (all reported with the results).

    Attributes:
        hidden: MLP widths of ``[s, a] -> hidden -> ds`` (paper: two layers of 512).
        inner_steps: inner gradient steps per task (paper: 16). 0 means no adaptation.
        inner_lr: inner step size (paper: 1e-3).
        lam: proximal strength lambda (> 0). Not reported by the paper; 2.0 is our default
            (the iMAML paper's Omniglot value).
        cg_steps: CG iterations of the implicit solve (>= 1; our default 5, not reported).
        cg_damping: extra identity in the CG operator ``(1 + cg_damping) v + H v / lam``.
        first_order: meta-gradient = ``grad L_query(phi*)`` without the solve.
        task_chunk: tasks adapted at once (memory and speed only; results do not depend on
            it). ``None`` (default): 16 on CPU -- per-task copies of a 2x512 MLP for more tasks
            make temporaries above glibc's 32 MB mmap threshold and the page faults cost more
            than the vectorisation gains -- and 256 on other devices.
        vectorize: ``True`` -> vmap over tasks; ``False`` -> a Python loop (benchmarks).
    """

    hidden: tuple[int, ...] = (512, 512)
    inner_steps: int = 16
    inner_lr: float = 1e-3
    lam: float = 2.0
    cg_steps: int = 5
    cg_damping: float = 0.0
    first_order: bool = False
    task_chunk: int | None = None
    vectorize: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", widths("hidden", self.hidden))
        for name, low in (("inner_steps", 0), ("cg_steps", 1), ("task_chunk", 1)):
            v = getattr(self, name)
            if name == "task_chunk" and v is None:
                continue
            if not _is_int(v) or v < low:
                raise ValueError(f"{name} must be {'None or ' if name == 'task_chunk' else ''}"
                                 f"an int >= {low}; got {v!r}")
        for name in ("inner_lr", "lam"):
            v = getattr(self, name)
            if not _is_num(v) or v <= 0:
                raise ValueError(f"{name} must be a positive number; got {v!r}")
        if not _is_num(self.cg_damping) or self.cg_damping < 0:
            raise ValueError(f"cg_damping must be a number >= 0; got {self.cg_damping!r}")
        for name in ("first_order", "vectorize"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False; got {getattr(self, name)!r}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# ---------------------------------------------------------------------- the autograd bridge
class ImplicitAdaptation(torch.autograd.Function):
    """``theta -> phi*`` (one copy per task) with the implicit-function backward.

    ``apply(model, x, y, *theta_values)``:

    * ``x (T, N, ds+da)``, ``y (T, N, ds)``: normalised support inputs and targets per task;
    * ``theta_values``: the dynamics MLP's parameters in ``model._param_names`` order;
    * returns the adapted parameters, each ``(T, *shape)``.

    Forward runs the inner loop (no graph). Backward receives ``dL/dphi*_b`` per task and
    returns ``sum_b (I + H_b / lam)^-1 dL/dphi*_b`` for every theta tensor (or
    ``sum_b dL/dphi*_b`` when ``first_order``). CG statistics are collected in
    ``model.last_cg_info``.
    """

    @staticmethod
    def forward(ctx: Any, model: IMAMLModel, x: torch.Tensor, y: torch.Tensor,
                *theta_values: torch.Tensor) -> tuple[torch.Tensor, ...]:
        theta = {k: v.detach() for k, v in zip(model._param_names, theta_values, strict=True)}
        phi = model._adapt_tasks(theta, x.detach(), y.detach())
        out = tuple(phi[k].contiguous() for k in model._param_names)
        ctx.model = model
        ctx.save_for_backward(x.detach(), y.detach(), *out)
        return out

    @staticmethod
    def backward(ctx: Any, *grads: torch.Tensor | None) -> tuple[torch.Tensor | None, ...]:
        model: IMAMLModel = ctx.model
        x, y, *phi_values = ctx.saved_tensors
        names = model._param_names
        g = {k: torch.zeros_like(p) if gk is None else gk
             for k, p, gk in zip(names, phi_values, grads, strict=True)}
        if model.config.first_order:
            sol = g
        else:
            phi = dict(zip(names, phi_values, strict=True))
            sol = model._solve_tasks(phi, x, y, g)
        return (None, None, None, *(sol[k].sum(dim=0) for k in names))


# ---------------------------------------------------------------------- the model
class IMAMLModel(DynamicsModel):
    """iMAML dynamics model: an MLP ``[s, a] -> hidden -> ds`` adapted per task at test time.

    ``forward(s, a, context)`` adapts a copy of the weights on each query's context
    ``(B, N, 2ds+da)`` with the inner loop (proximal term included) and predicts ``s'``
    ``(B, ds)`` in original units; ``N = 0`` means no adaptation (the meta-weights ``theta``).
    ``loss(batch)`` is the mean query MSE (normalised target space) at the adapted weights, and
    ``loss.backward()`` yields the implicit meta-gradient (see the module docstring).

    Args:
        state_dim, action_dim: ``ds``, ``da``.
        config: ``IMAMLConfig``.
    """

    name = "imaml"
    uses_context = True

    def __init__(self, state_dim: int, action_dim: int,
                 config: IMAMLConfig | None = None) -> None:
        super().__init__(state_dim, action_dim)
        self.config = IMAMLConfig() if config is None else config
        self.dynamics = DynamicsMLP(state_dim + action_dim, state_dim, self.config.hidden)
        self._param_names = tuple(n for n, _ in self.dynamics.named_parameters())
        self._cg_parts: list[dict[str, torch.Tensor]] = []

    # ------------------------------------------------------------------ functional pieces
    def theta(self) -> Params:
        """The meta-parameters as a dict ``name -> tensor`` (live, with gradients)."""
        return dict(self.dynamics.named_parameters())

    def task_loss(self, params: Params, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """One task's MSE: ``x (N, ds+da)`` normalised inputs, ``y (N, ds)`` normalised targets."""
        return torch.mean((functional_call(self.dynamics, params, (x,)) - y) ** 2)

    def _inputs(self, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        n = self.normalizer
        return torch.cat([n.states(s), n.actions(a)], dim=-1)

    def support_set(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw context ``(B, N, 2ds+da)`` -> normalised ``x (B, N, ds+da)``, ``y (B, N, ds)``."""
        ds, da = self.state_dim, self.action_dim
        s, a, s2 = context[..., :ds], context[..., ds:ds + da], context[..., ds + da:]
        return self._inputs(s, a), self.normalizer.target(s, s2)

    def _adapt_one(self, theta: Params, x: torch.Tensor, y: torch.Tensor) -> Params:
        c = self.config
        return inner_adapt(self.task_loss, theta, x, y, lam=c.lam, steps=c.inner_steps,
                           lr=c.inner_lr)

    def _adapt_tasks(self, theta: Params, x: torch.Tensor, y: torch.Tensor) -> Params:
        """Adapted weights ``(T, *shape)`` for supports ``x (T, N, in)``, ``y (T, N, ds)``."""
        with torch.enable_grad():
            return map_tasks(self._adapt_one, (theta,), (x, y), self.config.vectorize)

    def _solve_one(self, phi: Params, x: torch.Tensor, y: torch.Tensor, g: Params
                   ) -> tuple[Params, dict[str, torch.Tensor]]:
        c = self.config
        return implicit_meta_gradient(self.task_loss, phi, x, y, g, lam=c.lam,
                                      cg_steps=c.cg_steps, cg_damping=c.cg_damping)

    def _solve_tasks(self, phi: Params, x: torch.Tensor, y: torch.Tensor, g: Params) -> Params:
        with torch.enable_grad():
            sol, info = map_tasks(self._solve_one, (), (phi, x, y, g), self.config.vectorize)
        self._cg_parts.append({k: v.detach() for k, v in info.items()})
        return sol

    @property
    def last_cg_info(self) -> dict[str, torch.Tensor] | None:
        """CG statistics of the last backward pass, one entry per task ``(B,)``:
        ``iterations`` (CG updates done), ``negative_curvature`` (stopped at ``p^T A p <= 0``)
        and ``rel_residual`` (``||A x - g|| / ||g||``; NaN where the first step already met
        negative curvature and the identity was used). None before any backward."""
        if not self._cg_parts:
            return None
        return {k: torch.cat([part[k].reshape(-1) for part in self._cg_parts])
                for k in self._cg_parts[0]}

    def _predict_tasks(self, phi: Params, xq: torch.Tensor) -> torch.Tensor:
        """Per-task weights ``(T, ...)`` and one query input per task ``(T, in)`` -> ``(T, ds)``."""
        def one(p: Params, xi: torch.Tensor) -> torch.Tensor:
            return functional_call(self.dynamics, p, (xi.unsqueeze(0),)).squeeze(0)
        return map_tasks(one, (), (phi, xq), self.config.vectorize)

    @property
    def task_chunk(self) -> int:
        """Tasks adapted at once: ``config.task_chunk``, or 16 on CPU / 256 elsewhere."""
        if self.config.task_chunk is not None:
            return self.config.task_chunk
        return 16 if self.device.type == "cpu" else 256

    # ------------------------------------------------------------------ public API
    def adapted_params(self, context: torch.Tensor) -> Params:
        """The inner loop's weights for every row of ``context (B, N, 2ds+da)`` (raw units):
        dict of ``(B, *shape)`` tensors, no graph. ``N = 0`` gives ``theta`` repeated."""
        self._check_context(context)
        theta = {k: v.detach() for k, v in self.theta().items()}
        b = context.shape[0]
        if context.shape[1] == 0:
            return {k: v.expand(b, *v.shape).clone() for k, v in theta.items()}
        x, y = self.support_set(context)
        return self._adapt_tasks(theta, x, y)

    @torch.no_grad()
    def predict_candidates(self, s: torch.Tensor, actions: torch.Tensor, context: torch.Tensor,
                           params: torch.Tensor | None = None) -> torch.Tensor:
        """``DynamicsModel.predict_candidates`` adapting once per state (``G`` inner loops
        instead of ``G * P``): ``s (G, ds)``, ``actions (G, P, da)``, ``context (G, N, .)`` ->
        ``(G, P, ds)``; the same predictions as ``predict`` on the repeated batch."""
        if context.shape[1] == 0:
            return super().predict_candidates(s, actions, context, params)
        was_training = self.training
        self.eval()
        try:
            g, p = actions.shape[:2]
            phi = self.adapted_params(context)
            s_rep = s[:, None].expand(g, p, s.shape[-1]).reshape(g * p, -1)
            xq = self._inputs(s_rep, actions.reshape(g * p, -1)).reshape(g, p, -1)

            def one(w: Params, xi: torch.Tensor) -> torch.Tensor:  # (P, in) -> (P, ds)
                return functional_call(self.dynamics, w, (xi,))

            out = map_tasks(one, (), (phi, xq), self.config.vectorize)
            return self.normalizer.next_state(s_rep, out.reshape(g * p, -1)).reshape(g, p, -1)
        finally:
            self.train(was_training)

    def _check_context(self, context: torch.Tensor) -> None:
        if context.dim() != 3 or context.shape[2] != self.context_dim:
            raise ValueError(f"context must have shape (B, N, {self.context_dim}); got "
                             f"{tuple(context.shape)}")

    def normalized_output(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor | None,
                          params: torch.Tensor | None) -> torch.Tensor:
        """``(B, ds)`` normalised prediction after adapting on each row's context; differentiable
        w.r.t. ``theta`` through the implicit gradient when grad mode is on."""
        xq = self._inputs(s, a)
        if context is None or context.shape[1] == 0:
            return self.dynamics(xq)
        x, y = self.support_set(context)
        theta_values = [p for _, p in self.dynamics.named_parameters()]
        if torch.is_grad_enabled():
            self._cg_parts = []  # the backward of this batch refills it, chunk by chunk
        outs = []
        chunk = self.task_chunk
        for i in range(0, xq.shape[0], chunk):
            phi_values = ImplicitAdaptation.apply(self, x[i:i + chunk], y[i:i + chunk],
                                                  *theta_values)
            phi = dict(zip(self._param_names, phi_values, strict=True))
            outs.append(self._predict_tasks(phi, xq[i:i + chunk]))
        return torch.cat(outs, dim=0)

    @torch.no_grad()
    def inner_curve(self, s: torch.Tensor, a: torch.Tensor, context: torch.Tensor,
                    s_next: torch.Tensor, steps: int | None = None,
                    inner_lr: float | None = None) -> list[float]:
        """Query error along the inner loop on ONE environment (for a figure).

        Args:
            s, a, s_next: ``(Q, ds)``, ``(Q, da)``, ``(Q, ds)`` query transitions of the
                environment, original units.
            context: ``(N, 2ds+da)`` (or ``(1, N, 2ds+da)``) raw context points of it.
            steps: inner steps to run (default ``config.inner_steps``).
            inner_lr: inner learning rate to try (default ``config.inner_lr``); the model's
                config is not changed.

        Returns:
            ``steps + 1`` floats: the queries' MSE in original units (mean over ``Q`` and
            ``ds``) after 0, 1, ..., ``steps`` inner steps (same lr and lam).
        """
        if context.dim() == 3:
            if context.shape[0] != 1:
                raise ValueError(f"inner_curve takes ONE environment's context (N, "
                                 f"{self.context_dim}) or (1, N, {self.context_dim}); got "
                                 f"{tuple(context.shape)}")
            context = context[0]
        if context.dim() != 2 or context.shape[1] != self.context_dim or context.shape[0] < 1:
            raise ValueError(f"context must have shape (N >= 1, {self.context_dim}); got "
                             f"{tuple(context.shape)}")
        self._check_inputs(s, a, context[None].expand(s.shape[0], -1, -1), None)
        if s_next.shape != s.shape:
            raise ValueError(f"s_next must have the shape of s {tuple(s.shape)}; got "
                             f"{tuple(s_next.shape)}")
        steps = self.config.inner_steps if steps is None else int(steps)
        if steps < 0:
            raise ValueError(f"steps must be >= 0; got {steps}")
        c = self.config
        x, y = self.support_set(context[None])
        theta = {k: v.detach() for k, v in self.theta().items()}
        with torch.enable_grad():
            path = inner_adapt(self.task_loss, theta, x[0], y[0], lam=c.lam, steps=steps,
                               lr=c.inner_lr if inner_lr is None else float(inner_lr),
                               return_path=True)
        xq = self._inputs(s, a)
        out = []
        for phi in path:
            pred = self.normalizer.next_state(s, functional_call(self.dynamics, phi, (xq,)))
            out.append(float(((pred.double() - s_next.double()) ** 2).mean()))
        return out


def build_imaml(state_dim: int, action_dim: int, param_dim: int | None = None, *,
                hidden: Sequence[int] = (512, 512), inner_steps: int = 16,
                inner_lr: float = 1e-3, lam: float = 2.0, cg_steps: int = 5,
                cg_damping: float = 0.0, first_order: bool = False,
                task_chunk: int | None = None,
                vectorize: bool = True) -> IMAMLModel:
    """iMAML: ``[s, a] -> 512 -> 512 -> ds`` with the fields of ``IMAMLConfig`` (``param_dim``
    is ignored: iMAML never sees the true parameters)."""
    cfg = IMAMLConfig(hidden=hidden, inner_steps=inner_steps, inner_lr=inner_lr, lam=lam,
                      cg_steps=cg_steps, cg_damping=cg_damping, first_order=first_order,
                      task_chunk=task_chunk,
                      vectorize=vectorize)
    return IMAMLModel(state_dim, action_dim, cfg)

__all__ = ["IMAMLConfig", "IMAMLModel", "ImplicitAdaptation", "build_imaml",
           "conjugate_gradient", "hessian_vector_product", "implicit_meta_gradient",
           "inner_adapt", "map_tasks"]
