def hidden_test(answer):
    """Seeded cases with several failed simulations (NaN and -inf costs) and a fresh alpha.
    Seeds from ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 10])  # noqa: F821 - defined by the export
    for p, d, k in ((30, 4, 6), (12, 2, 3)):
        x = rng.normal(size=(p, d))
        costs = rng.uniform(0, 1, size=p)
        failed = rng.choice(p, size=3, replace=False)
        costs[failed[:2]], costs[failed[2]] = np.nan, -np.inf
        mean, std = rng.normal(size=d), rng.uniform(0.5, 2.0, size=d)
        alpha = float(rng.uniform(0.1, 0.4))
        elite = x[np.argsort(np.where(np.isfinite(costs), costs, np.inf))[:k]]
        want = (alpha * mean + (1 - alpha) * elite.mean(0),
                alpha * std + (1 - alpha) * elite.std(0, ddof=1))
        got = answer(x.copy(), costs.copy(), mean.copy(), std.copy(), k, alpha)
        for g, w, what in zip(got, want, ("mean", "std"), strict=True):
            if not np.allclose(np.asarray(g, dtype=float), w, rtol=1e-6):
                raise ExerciseError(f"P={p}, d={d}, alpha={alpha:.3f}: the new {what} differs")
    return "The refit holds with several failed simulations."
