def hidden_test(answer):
    """Shapes other than the public check's, with a different mean at every (s, a). Seeds from
    ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 8])  # noqa: F821 - defined by the export
    shapes = ((int(rng.integers(3, 11)), int(rng.integers(5, 16)), int(rng.integers(2, 6))),
              (int(rng.integers(2, 5)), int(rng.integers(2, 5)), int(rng.integers(5, 9))))
    for shape in shapes:
        nxt = rng.normal(size=shape) * rng.uniform(0.5, 4.0, size=(1, 1, shape[2])) \
            + 3.0 * rng.normal(size=(1, *shape[1:]))
        want = float(nxt.var(axis=0).mean())
        got = float(np.asarray(answer(nxt.copy())))
        if not np.isclose(got, want, rtol=1e-6):
            raise ExerciseError(f"shape {shape}: floor {got:.4g}, expected {want:.4g}")
    return "The floor holds on fresh shapes."
