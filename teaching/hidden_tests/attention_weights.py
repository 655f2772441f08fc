def hidden_test(answer):
    """Key dimensions other than 1 and 4: the scale is 1/sqrt(d), not a constant nor 1/d.
    Seeds from ``HIDDEN_SEED``."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 5])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    for d in rng.choice([3, 5, 6, 7, 9, 10, 11, 13, 15, 18], size=2, replace=False).tolist():
        b, n = int(rng.integers(2, 4)), int(rng.integers(5, 10))
        q, k = torch.randn(b, n, d, generator=gen), torch.randn(b, n, d, generator=gen)
        want = torch.softmax(q @ k.transpose(1, 2) / d**0.5, dim=-1)
        got = torch.as_tensor(answer(q.clone(), k.clone()))
        if tuple(got.shape) != (b, n, n) or not torch.allclose(got, want, atol=1e-5):
            raise ExerciseError(f"weights differ from softmax(q k^T / sqrt(d)) over the keys for "
                                f"d = {d}")
    return "The scale follows the key dimension."
