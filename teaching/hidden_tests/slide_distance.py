def hidden_test(answer):
    """Stopping distance on speeds and frictions that the public check never uses."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng(18_000)
    for v, mu in zip(rng.uniform(0.05, 2.0, 12), rng.uniform(0.01, 0.5, 12), strict=True):
        want = v**2 / (2 * mu * 9.81)
        got = float(answer(float(v), float(mu)))
        if not np.isclose(got, want, rtol=1e-3):
            raise ExerciseError(f"slide_distance({v:.3f}, {mu:.3f}) = {got:.4g}, expected "
                                f"{want:.4g}")
    return "The formula holds on fresh speeds and frictions."
