def hidden_test(answer):
    """Other sizes; batch elements must not mix; z of the union of two sets of different sizes
    is their size-weighted mean (not the sum, not the maximum); duplicating every point leaves
    z unchanged; the point network is nonlinear (z of {x, -x} is not z of {0, 0}). Seeds from
    ``HIDDEN_SEED``."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 3])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    c, latent, hidden = int(rng.integers(3, 8)), int(rng.integers(2, 6)), int(rng.integers(12, 33))
    b, n1, n2 = int(rng.integers(2, 5)), int(rng.integers(10, 16)), int(rng.integers(17, 24))
    with torch.random.fork_rng(devices=[]):  # the answer's own initialisation, seeded
        torch.manual_seed(int(rng.integers(2**62)))
        enc = answer(c, latent, hidden)

    def close(x, y):
        return tuple(x.shape) == tuple(y.shape) and torch.allclose(x, y, rtol=1e-4, atol=1e-5)

    ctx = torch.randn(b, n1, c, generator=gen)
    with torch.no_grad():
        z = enc(ctx)
        if tuple(z.shape) != (b, latent):
            raise ExerciseError(f"z must have shape ({b}, {latent}); got {tuple(z.shape)}")
        if not close(enc(ctx[:, torch.randperm(n1, generator=gen)]), z):
            raise ExerciseError("z changes when the context is shuffled")
        other = ctx.clone()
        other[-1] = torch.randn(n1, c, generator=gen)
        if not close(enc(other)[:-1], z[:-1]):
            raise ExerciseError("z of one batch element depends on another element's context")
        if tuple(enc(ctx[:, :1]).shape) != (b, latent):
            raise ExerciseError("one context point must work too")
        if not close(enc(torch.cat([ctx, ctx], dim=1)), z):
            raise ExerciseError("z changes when every context point is given twice: pool by "
                                "the mean, not the sum")
        more = torch.randn(b, n2, c, generator=gen)
        union = enc(torch.cat([ctx, more], dim=1))
        if not close(union, (n1 * z + n2 * enc(more)) / (n1 + n2)):
            raise ExerciseError(f"z of a set of {n1} points joined with a set of {n2} is not the "
                                "size-weighted mean of their z: average the points' features")
        x = 4.0 * torch.randn(b, 3, c, generator=gen)
        sym = enc(torch.cat([x, -x], dim=1))
        if torch.allclose(sym, enc(torch.zeros(b, 6, c)), rtol=1e-4, atol=1e-4):
            raise ExerciseError("z of the points {x, -x} equals z of {0, 0}: the per-point "
                                "network must be nonlinear and act on each point before the "
                                "mean")
    return "Permutation invariant, batch-independent, any N, a mean of nonlinear features."
