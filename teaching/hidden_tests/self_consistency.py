def hidden_test(answer):
    """Fresh clusters, compared with the package's definition. Seeds from ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.analysis.latent import self_consistency
    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 9])  # noqa: F821 - defined by the export
    for n_envs, per_env, spread in ((12, 9, 0.8), (5, 25, 0.4)):
        labels = rng.permutation(np.repeat(np.arange(n_envs) * 2 + 1, per_env))
        z = rng.normal(size=(n_envs, 4))[(labels - 1) // 2] + spread * rng.normal(
            size=(labels.size, 4))
        want = self_consistency(z, labels)
        got = float(answer(z.copy(), labels.copy()))
        if abs(got - want) > 1e-9:
            raise ExerciseError(f"{n_envs} envs: got {got:.4f}, expected {want:.4f}")
    return "Self-consistency agrees on fresh clusters."
