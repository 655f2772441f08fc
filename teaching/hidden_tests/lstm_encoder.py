def hidden_test(answer):
    """The LSTM encoder on sizes and seeds the public check never draws, including N = 0.
    Seeds from ``HIDDEN_SEED``."""
    import numpy as np
    import torch
    from torch import nn

    from iida_lite.course.grading import ExerciseError

    rng = np.random.default_rng([HIDDEN_SEED, 41])  # noqa: F821 - defined by the export
    with torch.random.fork_rng(devices=[]):  # seeded weights; the caller's RNG untouched
        torch.manual_seed(int(rng.integers(2**62)))
        for c, hidden, layers, latent, b, n in ((5, 7, 2, 3, 4, 6), (3, 4, 1, 2, 2, 1),
                                                (6, 8, 3, 4, 3, 0)):
            lstm = nn.LSTM(c, hidden, num_layers=layers, batch_first=True)
            head = nn.Linear(hidden, latent)
            no_context = torch.randn(latent)
            context = torch.randn(b, n, c)
            with torch.no_grad():
                if n == 0:
                    want = no_context.expand(b, -1)
                else:
                    _, (h_n, _) = lstm(context)
                    want = head(h_n[-1])
                got = answer(lstm, head, no_context, context.clone())
            if tuple(got.shape) != (b, latent):
                raise ExerciseError(f"N={n}: z must have shape ({b}, {latent}); got "
                                    f"{tuple(got.shape)}")
            if not torch.allclose(got, want, atol=1e-5):
                raise ExerciseError(f"layers={layers}, N={n}: z differs from the top layer's "
                                    "last hidden state through the head")
    return "The top layer's last state, through the head, on new sizes and N = 0."
