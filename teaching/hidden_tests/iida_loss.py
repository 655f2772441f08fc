def hidden_test(answer):
    """IIDA's loss on sizes and seeds the public check never draws, against the loss written
    out in torch (encode, average, concatenate, predict the standardised change, MSE). Seeds
    from ``HIDDEN_SEED``."""
    import numpy as np
    import torch
    from torch import nn

    from iida_lite.course.grading import ExerciseError
    from iida_lite.models.dynamics import Normalizer

    rng = np.random.default_rng([HIDDEN_SEED, 31])  # noqa: F821 - defined by the export
    with torch.random.fork_rng(devices=[]):  # seeded weights; the caller's RNG untouched
        torch.manual_seed(int(rng.integers(2**62)))
        for ds, da, latent, b, n in ((3, 2, 5, 4, 7), (1, 1, 2, 1, 1), (4, 3, 6, 5, 12)):
            c = 2 * ds + da
            g = nn.Sequential(nn.Linear(c, 9), nn.ReLU(), nn.Linear(9, latent))
            f = nn.Sequential(nn.Linear(ds + da + latent, 11), nn.ReLU(), nn.Linear(11, ds))
            norm = Normalizer(ds, da)
            with torch.no_grad():
                for name, dim in (("s", ds), ("a", da), ("d", ds)):
                    getattr(norm, f"{name}_mean").copy_(torch.as_tensor(rng.normal(size=dim)))
                    getattr(norm, f"{name}_std").copy_(torch.as_tensor(rng.uniform(0.3, 2.5,
                                                                                   dim)))
                norm.fitted.fill_(True)
            s = torch.as_tensor(rng.normal(size=(b, ds)), dtype=torch.float32)
            a = torch.as_tensor(rng.normal(size=(b, da)), dtype=torch.float32)
            s_next = s + torch.as_tensor(rng.normal(size=(b, ds)), dtype=torch.float32)
            context = torch.as_tensor(rng.normal(size=(b, n, c)), dtype=torch.float32)
            z = g(norm.context(context)).mean(dim=1)
            y = f(torch.cat([norm.states(s), norm.actions(a), z], dim=-1))
            want = torch.mean((y - norm.target(s, s_next)) ** 2).item()
            got = answer(g, f, norm, s.clone(), a.clone(), s_next.clone(), context.clone())
            if not isinstance(got, torch.Tensor) or got.dim() != 0:
                raise ExerciseError("the loss must be one scalar torch tensor")
            if not np.isclose(got.item(), want, rtol=1e-4, atol=1e-7):
                raise ExerciseError(f"ds={ds}, da={da}, N={n}: loss {got.item():.6g}, expected "
                                    f"{want:.6g}")
    return "The loss matches on new sizes, including N = 1 and a batch of one."
