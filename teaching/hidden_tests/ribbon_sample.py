def hidden_test(answer):
    """Other stripe counts and bounds; the allowed stripes equally likely, values uniform inside
    a stripe; the answer must use the rng it is given. Seeds from ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 1])  # noqa: F821 - defined by the export
    for _ in range(2):
        n_ribbons = int(rng.integers(6, 61))
        low = float(rng.uniform(-3.0, 3.0))
        high = low + float(rng.uniform(0.05, 4.0))
        allowed = np.sort(rng.choice(n_ribbons, size=4, replace=False))
        seed = int(rng.integers(2**62))
        what = f"{n_ribbons} stripes on [{low:.3g}, {high:.3g}]"
        x = np.asarray(answer(allowed.copy(), n_ribbons, low, high, 4000,
                              np.random.default_rng(seed)), dtype=float)
        if x.shape != (4000,) or np.any(x < low) or np.any(x > high):
            raise ExerciseError(f"{what}: expected 4000 values in [low, high]")
        pos = (x - low) / (high - low) * n_ribbons
        stripe = np.clip(pos.astype(int), 0, n_ribbons - 1)
        if not np.all(np.isin(stripe, allowed)):
            raise ExerciseError(f"{what}: values outside the allowed stripes")
        counts = np.array([(stripe == r).sum() for r in allowed])
        if counts.min() < 0.6 * 1000:
            raise ExerciseError(f"{what}: the allowed stripes should be equally likely; counts "
                                f"{counts.tolist()}")
        quarters = np.bincount(np.clip(((pos - stripe) * 4).astype(int), 0, 3), minlength=4)
        if quarters.min() < 0.6 * 1000:
            raise ExerciseError(f"{what}: values should spread uniformly inside their stripe; "
                                f"counts per quarter of a stripe {quarters.tolist()}")
        again = np.asarray(answer(allowed.copy(), n_ribbons, low, high, 4000,
                                  np.random.default_rng(seed)))
        other = np.asarray(answer(allowed.copy(), n_ribbons, low, high, 4000,
                                  np.random.default_rng(seed + 1)))
        if not np.array_equal(x, again) or np.array_equal(x, other):
            raise ExerciseError("draw from the rng argument (same seed, same values)")
    return "Stripes are equally likely, values uniform inside them, draws follow the given rng."
