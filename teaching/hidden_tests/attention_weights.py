def hidden_test(answer):
    """A key dimension other than 4: the scale is 1/sqrt(d), not a constant."""
    import torch

    from iida_lite.course.grading import ExerciseError

    gen = torch.Generator().manual_seed(18_005)
    q, k = torch.randn(2, 7, 9, generator=gen), torch.randn(2, 7, 9, generator=gen)
    want = torch.softmax(q @ k.transpose(1, 2) / 3.0, dim=-1)
    got = torch.as_tensor(answer(q, k))
    if tuple(got.shape) != (2, 7, 7) or not torch.allclose(got, want, atol=1e-5):
        raise ExerciseError("weights differ from softmax(q k^T / sqrt(d)) for d = 9")
    return "The scale follows the key dimension."
