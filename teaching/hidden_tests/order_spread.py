def hidden_test(answer):
    """Other models, batch and context size; compared with a long reference estimate; the
    spread scales like the predictions (a standard deviation of orders drawn from the given rng),
    is the sample standard deviation of the predictions the answer asked for, and is 0 for the
    average encoder. Seeds from ``HIDDEN_SEED``."""
    import numpy as np
    import torch

    from iida_lite.course.grading import ExerciseError
    from iida_lite.models.registry import make_model

    class Scaled:
        """The model with its predictions multiplied by ``factor``."""

        def __init__(self, model, factor):
            self._model, self._factor = model, factor

        def __call__(self, *args, **kwargs):
            return self._factor * self._model(*args, **kwargs)

        def __getattr__(self, name):
            return getattr(self._model, name)

    rng = np.random.default_rng([HIDDEN_SEED, 4])  # noqa: F821 - defined by the export
    gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
    s, a = torch.randn(6, 2, generator=gen), torch.randn(6, 2, generator=gen)
    ctx = torch.randn(6, 9, 6, generator=gen)
    small = dict(latent_dim=4, encoder_hidden=16, hidden=(16, 16))  # fast: 200 orders below
    lstm = make_model("iida-lstm", 2, 2, seed=int(rng.integers(2**31)), **small).eval()
    mean = make_model("iida-mean", 2, 2, seed=int(rng.integers(2**31)), **small).eval()
    seed = int(rng.integers(2**62))
    got = float(answer(lstm, s.clone(), a.clone(), ctx.clone(), 40, np.random.default_rng(seed)))
    with torch.no_grad():
        preds = torch.stack([lstm(s, a, ctx[:, torch.as_tensor(rng.permutation(9))])
                             for _ in range(200)])
    want = float(preds.std(dim=0).mean())
    if not 0.6 * want < got < 1.6 * want:
        raise ExerciseError(f"spread {got:.3g} is far from the reference {want:.3g}")
    scaled = float(answer(Scaled(lstm, 8.0), s.clone(), a.clone(), ctx.clone(), 40,
                          np.random.default_rng(seed)))
    if not np.isclose(scaled, 8.0 * got, rtol=1e-5):  # x 8 is exact in floating point
        raise ExerciseError(f"predictions 8 times larger, same rng seed: spread {scaled:.4g}, "
                            f"expected 8 x {got:.4g}: the spread is a standard deviation of "
                            "the predictions over orders drawn from `rng`")
    class Recording(Scaled):
        """The model, keeping every prediction it returns."""

        def __init__(self, model):
            super().__init__(model, 1.0)
            self.outputs = []

        def __call__(self, *args, **kwargs):
            out = self._model(*args, **kwargs)
            self.outputs.append(out.detach().double())
            return out

    seen = Recording(lstm)  # three orders: the sample and population std differ by 22%
    three = float(answer(seen, s.clone(), a.clone(), ctx.clone(), 3,
                         np.random.default_rng(seed + 2)))
    exact = float(torch.stack(seen.outputs).std(dim=0).mean()) if seen.outputs else float("nan")
    if not np.isclose(three, exact, rtol=1e-4):
        raise ExerciseError(f"three orders: spread {three:.4g}, while the sample standard "
                            f"deviation of the predictions your answer asked for gives "
                            f"{exact:.4g}")
    flat = float(answer(mean, s.clone(), a.clone(), ctx.clone(), 10,
                        np.random.default_rng(seed + 1)))
    if not abs(flat) < 1e-5:
        raise ExerciseError(f"the average encoder is order invariant, yet the spread is "
                            f"{flat:.3g}: take the std over the orders, for each query")
    return "The spread matches a long reference estimate and scales with the predictions."
