def hidden_test(answer):
    """Larger systems and fewer steps than dimensions (compared with textbook CG)."""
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

    gen = torch.Generator().manual_seed(18_006)
    for n, steps in ((10, 10), (12, 3)):
        m = torch.randn(n, n, generator=gen, dtype=torch.float64)
        a = m @ m.T + n * torch.eye(n, dtype=torch.float64)
        b = torch.randn(n, generator=gen, dtype=torch.float64)
        got = torch.as_tensor(answer(lambda v, a=a: a @ v, b, steps))
        if not torch.allclose(got, cg(lambda v, a=a: a @ v, b, steps), rtol=1e-6, atol=1e-9):
            raise ExerciseError(f"{n}x{n} system, {steps} steps: differs from CG started at 0")
    return "CG is exact after n steps and follows the iteration before."
