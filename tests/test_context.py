"""The context-aware dataset and its sampler."""

import numpy as np
import pytest

from iida_lite.data.context import FORMAT_VERSION, ContextDataset, ContextSampling


def toy(n_envs=6, per_env=12, seed=0):
    rng = np.random.default_rng(seed)
    ids = np.repeat(np.arange(n_envs) * 10 + 3, per_env)  # sparse labels on purpose
    rng.shuffle(ids)
    m = ids.size
    k = rng.uniform(0.5, 2.0, n_envs)
    s = rng.normal(size=(m, 2))
    a = rng.normal(size=(m, 1))
    dense = np.unique(ids, return_inverse=True)[1]
    s2 = s + k[dense, None] * a
    return ContextDataset.from_arrays(s, a, s2, ids, params=k[:, None], param_names=["k"],
                                      family="toy", split="train", seed=seed)


def test_labels_are_densified_and_params_follow():
    d = toy()
    assert d.n_envs == 6 and d.env_counts().tolist() == [12] * 6
    np.testing.assert_allclose(d.next_states - d.states,
                               np.repeat(d.params[d.env_ids, 0:1] * d.actions, 2, axis=1),
                               atol=1e-5)


@pytest.mark.parametrize("replace", [False, True])
def test_context_comes_from_the_same_env_and_excludes_the_query(replace):
    d = toy()
    q = np.arange(d.n_transitions)
    idx = d.context_indices(q, 8, np.random.default_rng(1), ContextSampling(replace=replace))
    assert idx.shape == (q.size, 8)
    assert np.all(d.env_ids[idx] == d.env_ids[q][:, None])
    assert not np.any(idx == q[:, None])
    if not replace:
        assert all(len(set(row)) == 8 for row in idx.tolist())


def test_query_may_be_included_when_asked():
    d = toy(n_envs=1, per_env=4)
    idx = d.context_indices(np.zeros(200, int), 4, np.random.default_rng(0),
                            ContextSampling(exclude_query=False))
    assert np.all(np.sort(idx, 1) == np.arange(4))


def test_batches_have_the_documented_shapes_and_n_can_vary():
    d = toy()
    rng = np.random.default_rng(0)
    b = d.sample_batch(16, 5, rng)
    assert b.s.shape == (16, 2) and b.a.shape == (16, 1) and b.context.shape == (16, 5, 5)
    assert b.params.shape == (16, 1)
    assert d.sample_batch(4, 0, rng).context.shape == (4, 0, 5)
    sizes = {d.sample_batch(4, (1, 3), rng).n_context for _ in range(50)}
    assert sizes == {1, 2, 3}
    # a context point is [s, a, s'] of a transition of the same environment
    idx = d.context_indices(np.array([0]), 3, np.random.default_rng(2))
    np.testing.assert_array_equal(d.points()[idx[0]],
                                  d.make_batch(np.array([0]), 3,
                                               np.random.default_rng(2)).context[0].numpy())


def test_full_pass_is_reproducible_under_a_seed():
    d = toy()
    a = [b.context for b in d.iter_batches(20, 4, seed=5)]
    b = [b.context for b in d.iter_batches(20, 4, seed=5)]
    assert sum(len(x) for x in a) == d.n_transitions
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_too_few_transitions_is_a_clear_error():
    d = toy(per_env=5)
    with pytest.raises(ValueError, match="cannot draw 5 context points"):
        d.sample_batch(3, 5, np.random.default_rng(0))


@pytest.mark.parametrize("bad", ["nan", "rows", "width", "ids"])
def test_bad_arrays_are_refused(bad):
    s, a, s2, ids = np.zeros((4, 2)), np.zeros((4, 1)), np.zeros((4, 2)), np.arange(4)
    if bad == "nan":
        s2[1, 0] = np.nan
    elif bad == "rows":
        a = np.zeros((3, 1))
    elif bad == "width":
        s2 = np.zeros((4, 3))
    else:
        ids = np.linspace(0, 1, 4)
    with pytest.raises(ValueError):
        ContextDataset.from_arrays(s, a, s2, ids)


def test_save_load_round_trip(tmp_path):
    d = toy()
    path = d.save(tmp_path / "toy.npz")
    e = ContextDataset.load(path)
    for name in ("states", "actions", "next_states", "env_ids", "params"):
        np.testing.assert_array_equal(getattr(d, name), getattr(e, name))
    assert e.meta == d.meta and e.param_names == ("k",)


def test_damaged_or_foreign_files_are_refused(tmp_path):
    path = toy().save(tmp_path / "toy.npz")
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated"):
        ContextDataset.load(tmp_path / "cut.npz")
    with pytest.raises(FileNotFoundError):
        ContextDataset.load(tmp_path / "missing.npz")
    import json
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    header = json.loads(str(arrays.pop("header")))
    header["format_version"] = FORMAT_VERSION + 1
    np.savez(tmp_path / "future.npz", header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="format version"):
        ContextDataset.load(tmp_path / "future.npz")


def test_large_environments_draw_distinct_uniform_contexts_by_rejection():
    """Above LARGE_ENV transitions the sampler switches to rejection: still the query's own
    environment, never the query, no repeats, and every member equally likely."""
    from iida_lite.data.context import LARGE_ENV
    m = LARGE_ENV + 808
    rng = np.random.default_rng(0)
    ids = np.repeat([0, 1], m)
    s = rng.normal(size=(2 * m, 1))
    d = ContextDataset.from_arrays(s, s, s, ids, family="toy", split="train", seed=0)
    q = np.concatenate([np.arange(0, 2 * m, 97), [0, m - 1, m, 2 * m - 1]])
    idx = d.context_indices(q, 64, np.random.default_rng(3))
    assert idx.shape == (q.size, 64)
    assert np.all(d.env_ids[idx] == d.env_ids[q][:, None])
    assert not np.any(idx == q[:, None])
    assert all(len(set(row)) == 64 for row in idx.tolist())
    # uniform: 64 points for each of 3000 queries of env 0 (query 0 excluded) -> each other member
    # is picked ~ 3000 * 64 / (m - 1) = 21 times; a chi-square test on the counts
    many = d.context_indices(np.zeros(3000, int), 64, np.random.default_rng(4))
    counts = np.bincount(many.ravel(), minlength=m)[:m]
    assert counts[0] == 0
    expected = 3000 * 64 / (m - 1)
    chi2 = float(((counts[1:] - expected) ** 2 / expected).sum())
    dof = m - 2
    assert abs(chi2 - dof) < 5 * np.sqrt(2 * dof)
    # the position inside a row is uniform too (the LSTM sees a random order)
    assert abs(np.mean(many[:, 0]) - m / 2) < 0.05 * m


def test_small_environments_keep_their_exact_old_samples():
    """The switch leaves every data set below LARGE_ENV on the key-based draw (same stream)."""
    d = toy()
    rng = np.random.default_rng(7)
    idx = d.context_indices(np.arange(5), 4, rng)
    order, offsets, counts = d._index()
    rng = np.random.default_rng(7)
    keys = rng.random((5, int(counts.max())))
    pos = d._cache["index"][3]
    keys[np.arange(5), pos[np.arange(5)]] = np.inf
    local = np.argpartition(keys, 3, axis=1)[:, :4]
    local = np.take_along_axis(local, np.argsort(np.take_along_axis(keys, local, 1), 1), 1)
    env = d.env_ids[np.arange(5)]
    np.testing.assert_array_equal(idx, order[offsets[env][:, None] + local])
