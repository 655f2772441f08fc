def hidden_test(answer):
    """Other models, batch and context size; compared with a long reference estimate."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError
    from iida_lite.models.registry import make_model

    gen = torch.Generator().manual_seed(18_004)
    s, a = torch.randn(6, 2, generator=gen), torch.randn(6, 2, generator=gen)
    ctx = torch.randn(6, 9, 6, generator=gen)
    lstm = make_model("iida-lstm", 2, 2, seed=4).eval()
    got = float(answer(lstm, s, a, ctx, 40, np.random.default_rng(1)))
    rng = np.random.default_rng(2)
    with torch.no_grad():
        preds = torch.stack([lstm(s, a, ctx[:, torch.as_tensor(rng.permutation(9))])
                             for _ in range(300)])
    want = float(preds.std(dim=0).mean())
    if not 0.6 * want < got < 1.6 * want:
        raise ExerciseError(f"spread {got:.3g} is far from the reference {want:.3g}")
    return "The spread matches a long reference estimate."
