def hidden_test(answer):
    """Other sizes; batch elements must not mix."""
    import torch

    from iida_lite.course.grading import ExerciseError

    gen = torch.Generator().manual_seed(18_003)
    torch.manual_seed(18_003)
    enc = answer(4, 3, 16)
    ctx = torch.randn(2, 11, 4, generator=gen)
    z = enc(ctx)
    if tuple(z.shape) != (2, 3):
        raise ExerciseError(f"z must have shape (2, 3); got {tuple(z.shape)}")
    if not torch.allclose(enc(ctx[:, torch.randperm(11, generator=gen)]), z, atol=1e-5):
        raise ExerciseError("z changes when the context is shuffled")
    other = ctx.clone()
    other[1] = torch.randn(11, 4, generator=gen)
    if not torch.allclose(enc(other)[0], z[0], atol=1e-5):
        raise ExerciseError("z of one batch element depends on another element's context")
    if tuple(enc(ctx[:, :1]).shape) != (2, 3):
        raise ExerciseError("one context point must work too")
    return "Permutation invariant, batch-independent, any N."
