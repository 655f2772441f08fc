def hidden_test(answer):
    """Other environments and states than the public check's. Seeds from ``HIDDEN_SEED``."""
    import numpy as np

    from iida_lite.course.grading import ExerciseError
    from iida_lite.data.relabel import random_transitions, relabel
    from iida_lite.envs.bodies import get_body

    rng = np.random.default_rng([HIDDEN_SEED, 7])  # noqa: F821 - defined by the export
    family = get_body("swimmer")
    states, actions = random_transitions(family, 2, rng, path_steps=4)
    models = family.build_models(family.space.sample_uniform(3, rng))
    want = relabel(family, models, states, actions, nthread=1)
    for e, model in enumerate(models):
        for t in range(len(states)):
            got = np.asarray(answer(model, states[t].copy(), actions[t].copy(),
                                    family.frame_skip), dtype=float)
            if got.shape != want[e, t].shape or not np.allclose(got, want[e, t], rtol=1e-7,
                                                                 atol=1e-9):
                raise ExerciseError(f"environment {e}, transition {t}: next state differs")
    return "Relabelled steps match the simulator on fresh environments."
