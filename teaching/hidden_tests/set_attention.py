def hidden_test(answer):
    """The set-attention encoder on sizes and seeds the public check never draws. Seeds from
    ``HIDDEN_SEED``."""
    import numpy as np
    import torch
    from torch import nn

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 51])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    with torch.random.fork_rng(devices=[]):  # seeded weights; the caller's RNG untouched
        torch.manual_seed(int(rng.integers(2**62)))
        for c, d, latent, b, n in ((5, 16, 3, 2, 9), (3, 2, 2, 3, 1), (4, 9, 5, 1, 13)):
            embed, head = nn.Linear(c, d), nn.Linear(d, latent)
            wq, wk, wv = nn.Linear(d, d), nn.Linear(d, d), nn.Linear(d, d)
            context = torch.randn(b, n, c, generator=gen)
            with torch.no_grad():
                x = embed(context)
                alpha = torch.softmax(wq(x) @ wk(x).transpose(-1, -2) / d**0.5, dim=-1)
                want = head((alpha @ wv(x)).mean(dim=1))
                got = answer(embed, wq, wk, wv, head, context.clone())
                perm = torch.randperm(n, generator=gen)
                shuffled = answer(embed, wq, wk, wv, head, context[:, perm].clone())
            if tuple(got.shape) != (b, latent):
                raise ExerciseError(f"z must have shape ({b}, {latent}); got {tuple(got.shape)}")
            if not torch.allclose(got, want, atol=1e-5):
                raise ExerciseError(f"d={d}, N={n}: z differs from scaled dot-product attention "
                                    "over the points, mean pooled")
            if not torch.allclose(shuffled, got, atol=1e-5):
                raise ExerciseError("z changes when the context points are shuffled")
    return "Scaled by the width, pooled, order-free on new sizes."
