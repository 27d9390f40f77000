"""Skin weights: k non-negative weights per vertex fitted to replay a cage animation."""

import itertools

import numpy as np
import pytest

from cagetrack.rig.skin import (ExactSum, RegenerationError, _backward, _nonnegative_fit,
                                regeneration_error, skin_weights, skinned_positions)


def peaked_weights(m, n, seed, signed=False):
    """(m, n) rows summing to one, peaked like harmonic coordinates (or with some negative
    entries, like mean value coordinates)."""
    rng = np.random.default_rng(seed)
    w = rng.random((m, n)) ** 6
    if signed:
        w -= 0.1 * rng.random((m, n)) ** 6
    return w / w.sum(axis=1, keepdims=True)


def moving_cages(n, frames, seed):
    """A rest cage and cages that move it non-rigidly: (frames + 1, n, 3), rest first."""
    rng = np.random.default_rng(seed)
    rest = rng.normal(size=(n, 3))
    return np.concatenate([rest[None], rest + 0.2 * rng.normal(size=(frames, n, 3))])


def per_vertex_error(H, indices, skin, cages):
    """Squared distance to H's regeneration, summed over the frames, per vertex."""
    return (np.linalg.norm(skinned_positions(indices, skin, cages) - H @ cages, axis=2)
            ** 2).sum(axis=0)


@pytest.mark.parametrize("signed", [False, True])
@pytest.mark.parametrize("fitted", [False, True])
def test_a_skin_is_a_nonnegative_partition_of_unity(signed, fitted):
    H = peaked_weights(300, 40, seed=1, signed=signed)
    cages = moving_cages(40, 6, seed=2) if fitted else None
    idx, w = skin_weights(H, 6, cages)
    assert idx.shape == w.shape == (300, 6)
    assert (w >= 0).all() and np.abs(w.sum(axis=1) - 1).max() < 1e-12
    assert (np.diff(idx, axis=1) > 0).all() and idx.min() >= 0 and idx.max() < 40


def test_without_cages_the_largest_weights_clipped_and_renormalized():
    H = peaked_weights(200, 30, seed=3, signed=True)
    idx, w = skin_weights(H, 5)
    kept = np.take_along_axis(H, idx, axis=1)
    others = H.copy()
    np.put_along_axis(others, idx, -np.inf, axis=1)
    assert (others.max(axis=1) <= kept.min(axis=1)).all()
    clipped = np.maximum(kept, 0)
    np.testing.assert_allclose(w, clipped / clipped.sum(axis=1, keepdims=True), atol=1e-15)


def test_a_weight_matrix_with_k_weights_a_row_is_recovered_exactly():
    # Rows of at most k non-zero weights: the truth is a skin, and the fit finds it.
    rng = np.random.default_rng(4)
    m, n, k = 400, 30, 5
    H = np.zeros((m, n))
    for i in range(m):
        support = rng.choice(n, size=rng.integers(1, k + 1), replace=False)
        H[i, support] = rng.random(support.size) + 0.05
    H /= H.sum(axis=1, keepdims=True)
    cages = moving_cages(n, 12, seed=5)
    idx, w = skin_weights(H, k, cages)
    dense = np.zeros_like(H)
    np.put_along_axis(dense, idx, w, axis=1)
    # The ridge pulls towards H itself, so nothing but rounding is left.
    np.testing.assert_allclose(dense, H, atol=1e-9)


def test_k_covering_the_cage_keeps_h():
    H = peaked_weights(100, 12, seed=6)
    idx, w = skin_weights(H, 50, moving_cages(12, 4, seed=7))
    assert (idx == np.arange(12)).all()
    np.testing.assert_allclose(w, H, atol=1e-9)


@pytest.mark.parametrize("signed", [False, True])
def test_the_fit_never_does_worse_than_the_largest_weights(signed):
    H = peaked_weights(400, 30, seed=8, signed=signed)
    cages = moving_cages(30, 9, seed=9)
    plain = per_vertex_error(H, *skin_weights(H, 5), cages)
    fitted = per_vertex_error(H, *skin_weights(H, 5, cages), cages)
    # Least squares over these frames, less a ridge of 1e-6 of the trajectories' spread.
    scale = (np.linalg.norm(cages, axis=2) ** 2).sum()
    assert (fitted <= plain + 1e-6 * scale).all()
    assert fitted.sum() < 0.3 * plain.sum()


def test_moving_the_whole_scene_changes_no_weight():
    H = peaked_weights(200, 25, seed=10)
    cages = moving_cages(25, 8, seed=11)
    idx, w = skin_weights(H, 6, cages)
    idx2, w2 = skin_weights(H, 6, cages + np.array([3.0, -7.0, 11.0]))
    assert (idx == idx2).all()
    np.testing.assert_allclose(w, w2, atol=1e-9)


def direct_fit(q, p):
    """``min w'Qw - 2p'w`` subject to ``sum w = 1`` by the KKT system: (w, objective)."""
    s = len(p)
    kkt = np.block([[q, np.ones((s, 1))], [np.ones((1, s)), np.zeros((1, 1))]])
    w = np.linalg.solve(kkt, np.append(p, 1.0))[:s]
    return w, w @ q @ w - 2 * p @ w


def test_backward_elimination_drops_what_costs_least_each_step():
    # Against brute force: at every step, solve every one-smaller problem directly and
    # drop the weight whose removal leaves the smallest residual.
    rng = np.random.default_rng(12)
    c, n, pool, k = 30, 14, 9, 4
    h = peaked_weights(c, n, seed=13)
    trajectories = rng.normal(size=(n, 20))
    gram = trajectories @ trajectories.T
    cross = h @ gram
    ridge = np.full(c, 1e-3)
    candidates = np.sort(np.argsort(-h, axis=1)[:, :pool], axis=1)
    got = _backward(h, gram, cross, ridge, candidates, k)
    for i in range(c):
        alive = list(candidates[i])
        while len(alive) > k:
            def left(drop):
                support = [j for j in alive if j != drop]
                q = gram[np.ix_(support, support)] + ridge[i] * np.eye(len(support))
                return direct_fit(q, cross[i, support] + ridge[i] * h[i, support])[1]
            alive.remove(min(alive, key=left))
        assert sorted(got[i]) == sorted(alive)


@pytest.mark.parametrize("start_at", ["centre", "corner"])
def test_the_nonnegative_fit_is_the_optimum(start_at):
    # Against every sign pattern: the best fit over all subsets of free weights whose
    # equality-constrained optimum is non-negative. From a corner of the simplex the
    # weights fixed at zero must be freed on the way.
    rng = np.random.default_rng(14)
    c, n = 40, 6
    h = peaked_weights(c, n, seed=15)
    trajectories = rng.normal(size=(n, 8))
    gram = trajectories @ trajectories.T
    cross = h @ gram + rng.normal(scale=2.0, size=(c, n))   # targets off the simplex
    ridge = np.full(c, 1e-6)
    support = np.broadcast_to(np.arange(n), (c, n)).copy()
    start = np.full((c, n), 1.0 / n) if start_at == "centre" else np.eye(n)[[0] * c]
    w, objective = _nonnegative_fit(h, gram, cross, ridge, support, start)
    assert (w >= 0).all() and np.abs(w.sum(axis=1) - 1).max() < 1e-12
    for i in range(c):
        q = gram + ridge[i] * np.eye(n)
        p = cross[i] + ridge[i] * h[i]
        best = np.inf
        for size in range(1, n + 1):
            for free in itertools.combinations(range(n), size):
                x, value = direct_fit(q[np.ix_(free, free)], p[list(free)])
                if (x >= -1e-12).all():
                    best = min(best, value)
        assert objective[i] == pytest.approx(best, abs=1e-9 * max(1.0, abs(best)))
        assert w[i] @ q @ w[i] - 2 * p @ w[i] == pytest.approx(objective[i], abs=1e-9)


def test_skinned_positions_and_their_error():
    H = peaked_weights(50, 10, seed=16)
    cages = moving_cages(10, 3, seed=17)
    idx, w = skin_weights(H, 3)
    dense = np.zeros_like(H)
    np.put_along_axis(dense, idx, w, axis=1)
    got = skinned_positions(idx, w, cages)
    np.testing.assert_allclose(got, dense @ cages, atol=1e-13)
    d = np.linalg.norm(got - H @ cages, axis=2)
    err = regeneration_error(H @ cages, got)
    assert err == pytest.approx({"rms": np.sqrt(np.mean(d ** 2)), "max": d.max()})


@pytest.mark.parametrize("n", [1, 7, 8, 128, 129, 1000, 4099, 50_017])
def test_a_sum_in_blocks_is_numpys_sum_of_the_whole_to_the_last_bit(n):
    # Values over many orders of magnitude (so that another order of additions rounds
    # differently), summed in blocks of every kind of size and position: runs split
    # across blocks, blocks inside one run.
    rng = np.random.default_rng(n)
    values = rng.lognormal(0.0, 5.0, n)
    for cuts in ([], [1], [n // 2], sorted(rng.choice(n, min(n - 1, 9), replace=False) + 1),
                 list(range(3, n, 61)), list(range(5, n, 9))):
        total = ExactSum(n)
        for block in np.split(values, [c for c in cuts if 0 < c < n]):
            total.add(block)
        assert total.total() == np.sum(values)
    short = ExactSum(n + 1)
    short.add(values)
    with pytest.raises(ValueError, match=f"{n} of the {n + 1} values are in"):
        short.total()


def test_a_regeneration_error_in_blocks_of_frames_is_the_wholes():
    rng = np.random.default_rng(5)
    expected = rng.normal(size=(23, 301, 3))
    got = expected + 1e-3 * rng.normal(size=expected.shape)
    d = np.linalg.norm(got - expected, axis=2)
    whole = regeneration_error(expected, got)
    assert whole == {"rms": float(np.sqrt(np.mean(d ** 2))), "max": float(d.max())}
    for size in (1, 4, 23):
        error = RegenerationError(23, 301)
        for k in range(0, 23, size):
            np.testing.assert_array_equal(error.add(expected[k:k + size], got[k:k + size]),
                                          d[k:k + size])
        assert error.result() == whole
    with pytest.raises(ValueError, match="the 6923 values"):
        error.add(expected[:1], got[:1])


def test_bad_input_is_refused():
    H = peaked_weights(5, 4, seed=18)
    with pytest.raises(ValueError, match="weights must be"):
        skin_weights(np.ones(5), 2)
    with pytest.raises(ValueError, match="k an integer"):
        skin_weights(H, 0)
    with pytest.raises(ValueError, match="no positive weight"):
        skin_weights(np.zeros((3, 4)), 2)
    with pytest.raises(ValueError, match=r"cages must be \(F, 4, 3\)"):
        skin_weights(H, 2, np.zeros((2, 5, 3)))


def test_cages_in_blocks_fit_the_skin_of_their_concatenation_to_the_last_bit():
    h = peaked_weights(700, 30, seed=5)
    cages = moving_cages(30, 1100, seed=6)       # more frames than one centring pass
    whole = skin_weights(h, 6, cages)
    blocks = skin_weights(h, 6, [cages[:1], cages[1:600], cages[600:]])
    for a, b in zip(whole, blocks):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match=r"cages must be \(F, 30, 3\)"):
        skin_weights(h, 6, [cages[:1], cages[1:, :5]])
