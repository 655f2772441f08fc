def hidden_test(answer):
    """Stopping distance on speeds and frictions beyond the public check's domain (faster
    pucks, grippier surfaces, a puck at rest), drawn from this term's ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 0])  # noqa: F821 - defined by the export
    cases = [(0.0, 0.3)]
    cases += list(zip(rng.uniform(2.5, 8.0, 6), rng.uniform(0.85, 1.5, 6), strict=True))
    cases += list(zip(rng.uniform(0.05, 2.0, 6), rng.uniform(0.01, 0.5, 6), strict=True))
    for v, mu in cases:
        want = v**2 / (2 * mu * 9.81)
        got = float(answer(float(v), float(mu)))
        if not np.isclose(got, want, rtol=1e-3, atol=1e-9):
            raise ExerciseError(f"slide_distance({v:.3f}, {mu:.3f}) = {got:.4g}, expected "
                                f"{want:.4g}")
    return "The formula holds on fresh speeds and frictions, also beyond the public ones."
