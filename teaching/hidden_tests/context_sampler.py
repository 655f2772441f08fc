def hidden_test(answer):
    """A bigger dataset with shuffled environments and larger contexts; the draws follow the
    given rng and are random. Seeds from ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 2])  # noqa: F821 - defined by the export
    sizes = rng.integers(25, 45, size=9)
    env_ids = rng.permutation(np.repeat(rng.permutation(40)[:9] * 3 + 2, sizes))

    def draw(query, n, seed):
        idx = np.asarray(answer(env_ids.copy(), int(query), n, np.random.default_rng(seed)))
        if idx.shape != (n,) or not np.issubdtype(idx.dtype, np.integer):
            raise ExerciseError(f"expected {n} integer indices, got {idx.dtype} {idx.shape}")
        if np.any(idx < 0) or np.any(idx >= env_ids.size):
            raise ExerciseError(f"indices must lie in [0, {env_ids.size})")
        if np.any(env_ids[idx] != env_ids[query]) or query in idx:
            raise ExerciseError("context must come from the query's environment, without the "
                                "query itself")
        if len(set(idx.tolist())) != n:
            raise ExerciseError("draw without replacement")
        return idx

    for query in rng.choice(env_ids.size, size=6, replace=False):
        pool = int(np.sum(env_ids == env_ids[query])) - 1
        for n in (1, int(rng.integers(2, pool)), pool):
            seed = int(rng.integers(2**62))
            if not np.array_equal(draw(query, n, seed), draw(query, n, seed)):
                raise ExerciseError("two generators of the same seed gave different contexts: "
                                    "draw every random number from `rng`")
    query = int(rng.integers(env_ids.size))
    members = np.flatnonzero(env_ids == env_ids[query])
    seen = np.concatenate([draw(query, 16, int(s)) for s in rng.integers(2**62, size=40)])
    if set(seen.tolist()) != set(members.tolist()) - {query}:
        raise ExerciseError("over 40 draws of 16 some transitions of the environment never "
                            "appeared: draw the context at random")
    return "Context sampling holds on a larger, shuffled dataset and is random."
