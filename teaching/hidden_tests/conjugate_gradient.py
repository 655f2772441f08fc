def hidden_test(answer):
    """Larger systems and fewer steps than dimensions (compared with textbook CG). Seeds from
    ``HIDDEN_SEED``."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError

    def cg(matvec, b, steps):
        x, r = torch.zeros_like(b), b.clone()
        p, rr = r.clone(), r @ r
        for _ in range(steps):
            ap = matvec(p)
            alpha = rr / (p @ ap)
            x, r = x + alpha * p, r - alpha * ap
            rr_new = r @ r
            p, rr = r + (rr_new / rr) * p, rr_new
        return x

    rng = np.random.default_rng([HIDDEN_SEED, 6])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    n_full, n_part = int(rng.integers(8, 15)), int(rng.integers(10, 17))
    cases = ((n_full, n_full), (n_part, int(rng.integers(2, 5))), (n_part, n_part // 2))
    for n, steps in cases:
        m = torch.randn(n, n, generator=gen, dtype=torch.float64)
        a = m @ m.T + n * torch.eye(n, dtype=torch.float64)
        b = torch.randn(n, generator=gen, dtype=torch.float64)
        got = torch.as_tensor(answer(lambda v, a=a: a @ v, b.clone(), steps))
        want = cg(lambda v, a=a: a @ v, b, steps)
        if got.shape != want.shape or not torch.allclose(got, want, rtol=1e-6, atol=1e-9):
            raise ExerciseError(f"{n}x{n} system, {steps} steps: differs from CG started at 0")
    return "CG is exact after n steps and follows the iteration before."
