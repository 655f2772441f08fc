def hidden_test(answer):
    """Other stripe counts and bounds; the answer must use the rng it is given."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng(18_001)
    for n_ribbons, low, high in ((7, 1.0, 3.0), (50, -0.2, 0.1)):
        allowed = np.sort(rng.choice(n_ribbons, size=4, replace=False))
        x = np.asarray(answer(allowed, n_ribbons, low, high, 4000, np.random.default_rng(5)),
                       dtype=float)
        if x.shape != (4000,) or np.any(x < low) or np.any(x > high):
            raise ExerciseError(f"{n_ribbons} stripes: expected 4000 values in [{low}, {high}]")
        stripe = np.clip(((x - low) / (high - low) * n_ribbons).astype(int), 0, n_ribbons - 1)
        if not np.all(np.isin(stripe, allowed)):
            raise ExerciseError(f"{n_ribbons} stripes: values outside the allowed stripes")
        counts = np.array([(stripe == r).sum() for r in allowed])
        if counts.min() < 0.6 * 1000:
            raise ExerciseError(f"{n_ribbons} stripes: the allowed stripes should be equally "
                                f"likely; counts {counts.tolist()}")
        again = np.asarray(answer(allowed, n_ribbons, low, high, 4000, np.random.default_rng(5)))
        other = np.asarray(answer(allowed, n_ribbons, low, high, 4000, np.random.default_rng(6)))
        if not np.array_equal(x, again) or np.array_equal(x, other):
            raise ExerciseError("draw from the rng argument (same seed, same values)")
    return "Stripes are equally likely and the draws follow the given rng."
