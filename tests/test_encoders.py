"""Context encoders: shapes for every N (0 and 1 included), invariance, attention weights."""

from __future__ import annotations

import pytest
import torch

from iida_lite.models.encoders import LSTMEncoder, MeanEncoder, TransformerEncoder

C = 5  # context width of ds=2, da=1
LATENT = 8

ENCODERS = {
    "mean": lambda: MeanEncoder(C, LATENT),
    "lstm": lambda: LSTMEncoder(C, LATENT, hidden=32),
    "lstm-1layer": lambda: LSTMEncoder(C, LATENT, hidden=32, num_layers=1),
    "transformer-faithful": lambda: TransformerEncoder(C, LATENT, block="faithful"),
    "transformer-standard": lambda: TransformerEncoder(C, LATENT, block="standard"),
}
INVARIANT = ["mean", "transformer-faithful", "transformer-standard"]


def _encoder(name: str) -> torch.nn.Module:
    torch.manual_seed(0)
    return ENCODERS[name]().eval()


def _context(b: int, n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, n, C, generator=g)


@pytest.mark.parametrize("name", list(ENCODERS))
@pytest.mark.parametrize("n", [0, 1, 2, 9])
def test_any_number_of_points(name: str, n: int) -> None:
    enc = _encoder(name)
    z = enc(_context(4, n))
    assert z.shape == (4, LATENT)
    assert torch.isfinite(z).all()


@pytest.mark.parametrize("name", list(ENCODERS))
def test_no_context_vector_is_learned(name: str) -> None:
    enc = _encoder(name).train()
    z = enc(_context(3, 0))
    assert torch.equal(z, enc.no_context.expand(3, -1))
    z.sum().backward()
    assert enc.no_context.grad is not None
    assert torch.allclose(enc.no_context.grad, torch.full((LATENT,), 3.0))


@pytest.mark.parametrize("name", list(ENCODERS))
def test_gradients_reach_every_encoder_weight(name: str) -> None:
    enc = _encoder(name).train()
    enc(_context(4, 6)).pow(2).sum().backward()
    for pname, p in enc.named_parameters():
        if pname == "no_context":
            continue
        assert p.grad is not None and torch.isfinite(p.grad).all(), pname
        assert p.grad.abs().sum() > 0, pname


@pytest.mark.parametrize("name", INVARIANT)
def test_permutation_invariance(name: str) -> None:
    enc = _encoder(name)
    ctx = _context(6, 10, seed=1)
    perm = torch.randperm(10, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        torch.testing.assert_close(enc(ctx), enc(ctx[:, perm]), atol=1e-5, rtol=1e-5)


def test_lstm_is_not_permutation_invariant() -> None:
    enc = _encoder("lstm")
    ctx = _context(6, 10, seed=1)
    with torch.no_grad():
        z, z_rev = enc(ctx), enc(ctx.flip(1))
    assert not torch.allclose(z, z_rev, atol=1e-4)
    assert not LSTMEncoder.order_invariant and MeanEncoder.order_invariant


@pytest.mark.parametrize("name", INVARIANT)
def test_single_point_pools_the_point_axis(name: str) -> None:
    """N=1 must reduce over points (the original transformer reduced the wrong axis)."""
    enc = _encoder(name)
    one = _context(5, 1, seed=3)
    with torch.no_grad():
        torch.testing.assert_close(enc(one), enc(one.expand(5, 4, C)), atol=1e-5, rtol=1e-5)
        # and each row is encoded on its own: no mixing across the batch
        torch.testing.assert_close(enc(one)[2:3], enc(one[2:3]), atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("block", ["faithful", "standard"])
def test_attention_weights(block: str) -> None:
    torch.manual_seed(0)
    enc = TransformerEncoder(C, LATENT, block=block).eval()
    with torch.no_grad():
        w = enc.attention_weights(_context(3, 7))
        assert w.shape == (3, 5, 7, 7)
        torch.testing.assert_close(w.sum(-1), torch.ones(3, 5, 7))
        assert enc.attention_weights(_context(3, 7), average_heads=True).shape == (3, 1, 7, 7)
        assert enc.attention_weights(_context(3, 0)).shape == (3, 5, 0, 0)
        torch.testing.assert_close(enc.attention_weights(_context(2, 1)), torch.ones(2, 5, 1, 1))


def test_dropout_only_in_train_mode() -> None:
    torch.manual_seed(0)
    enc = TransformerEncoder(C, LATENT, block="faithful", dropout=0.5)
    ctx = _context(4, 6)
    enc.eval()
    assert torch.equal(enc(ctx), enc(ctx))
    enc.train()
    assert not torch.equal(enc(ctx), enc(ctx))


def test_bad_inputs_and_arguments() -> None:
    enc = _encoder("mean")
    with pytest.raises(ValueError, match=r"\(B, N, 5\)"):
        enc(torch.zeros(2, 3, 4))
    with pytest.raises(ValueError, match=r"\(B, N, 5\)"):
        enc(torch.zeros(2, 5))
    with pytest.raises(ValueError, match="faithful"):
        TransformerEncoder(C, block="residual")
    with pytest.raises(ValueError, match="divisible"):
        TransformerEncoder(C, d_model=120, n_heads=7)
    with pytest.raises(ValueError, match="latent_dim"):
        MeanEncoder(C, latent_dim=0)
    with pytest.raises(ValueError, match="n_layers"):
        TransformerEncoder(C, block="faithful", n_layers=2)


def test_paper_sizes() -> None:
    lstm = LSTMEncoder(C)
    assert (lstm.lstm.num_layers, lstm.lstm.hidden_size, lstm.latent_dim) == (2, 256, 8)
    tfm = TransformerEncoder(C)
    assert (tfm.d_model, tfm.n_heads, tfm.block_type) == (120, 5, "standard")
    assert MeanEncoder(C).net[0].out_features == 256
