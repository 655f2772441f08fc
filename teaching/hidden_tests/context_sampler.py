def hidden_test(answer):
    """A bigger dataset with shuffled environments and larger contexts."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng(18_002)
    env_ids = rng.permutation(np.repeat(np.arange(9) * 5 + 3, 40))
    for query in rng.choice(env_ids.size, size=6, replace=False):
        for n in (3, 16, 39):
            idx = np.asarray(answer(env_ids, int(query), n, np.random.default_rng(n)))
            if idx.shape != (n,) or not np.issubdtype(idx.dtype, np.integer):
                raise ExerciseError(f"expected {n} integer indices, got {idx.dtype} {idx.shape}")
            if np.any(env_ids[idx] != env_ids[query]) or query in idx:
                raise ExerciseError("context must come from the query's environment, without "
                                    "the query itself")
            if len(set(idx.tolist())) != n:
                raise ExerciseError("draw without replacement")
    return "Context sampling holds on a larger, shuffled dataset."
