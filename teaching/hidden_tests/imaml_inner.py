def hidden_test(answer):
    """iMAML's inner loop on a least-squares task the public check never draws. Seeds from
    ``HIDDEN_SEED``."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 61])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    x = torch.randn(12, 3, generator=gen)
    y = torch.randn(12, 2, generator=gen)
    theta = {"w": torch.randn(3, 2, generator=gen), "b": torch.randn(2, generator=gen)}

    def loss_fn(p):
        return torch.mean((x @ p["w"] + p["b"] - y) ** 2)

    for lam, steps, lr in ((0.5, 3, 0.1), (4.0, 7, 0.05), (0.0, 2, 0.2)):
        phi = {k: v.clone() for k, v in theta.items()}
        for _ in range(steps):
            leaves = {k: v.detach().requires_grad_(True) for k, v in phi.items()}
            grads = torch.autograd.grad(loss_fn(leaves), list(leaves.values()))
            phi = {k: (leaves[k] - lr * (gk + lam * (leaves[k] - theta[k]))).detach()
                   for k, gk in zip(leaves, grads, strict=True)}
        got = answer(loss_fn, {k: v.clone() for k, v in theta.items()}, lam, steps, lr)
        for k in theta:
            if k not in got or not torch.allclose(got[k], phi[k], atol=1e-5):
                raise ExerciseError(f"lam={lam}, steps={steps}: phi[{k!r}] differs from "
                                    "gradient steps on loss + lam/2 |phi - theta|^2")
    return "Proximal gradient steps match, with and without the proximal term."
