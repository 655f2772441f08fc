def hidden_test(answer):
    """Seeded shapes other than the public check's."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng(18_008)
    for shape in ((5, 9, 4), (3, 2, 7)):
        nxt = rng.normal(size=shape) * rng.uniform(0.5, 4.0, size=(1, 1, shape[2]))
        want = float(nxt.var(axis=0).mean())
        got = float(np.asarray(answer(nxt.copy())))
        if not np.isclose(got, want, rtol=1e-6):
            raise ExerciseError(f"shape {shape}: floor {got:.4g}, expected {want:.4g}")
    return "The floor holds on fresh shapes."
