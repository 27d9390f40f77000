import numpy as np
import pytest
from scipy.spatial import cKDTree

from cagetrack.errors import InputError
from cagetrack.fit.constraints import (
    constraint_count,
    farthest_points,
    read_constraint_list,
    select_constraints,
)


def cloud(m, seed=0):
    return np.random.default_rng(seed).normal(size=(m, 3))


@pytest.mark.parametrize("strategy", ["random", "even"])
def test_reproducible_sized_and_seeded(strategy):
    v = cloud(2000)
    a = select_constraints(v, fraction=0.05, seed=7, strategy=strategy)
    b = select_constraints(v, fraction=0.05, seed=7, strategy=strategy)
    c = select_constraints(v, fraction=0.05, seed=8, strategy=strategy)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.size == 100 and a.dtype == np.int64 and np.all(np.diff(a) > 0)
    np.testing.assert_array_equal(select_constraints(v[:10], fraction=1.0, seed=0,
                                                     strategy=strategy), np.arange(10))


def test_counts():
    assert constraint_count(10002, 0.05) == 500
    assert constraint_count(10, 0.01) == 1
    assert constraint_count(10, 1.0) == 10
    assert constraint_count(10002, 0.05, minimum=3 * 400) == 1200   # a large cage
    assert constraint_count(10002, 0.05, minimum=3 * 141) == 500
    assert constraint_count(10, 0.05, minimum=50) == 10
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="fraction must be in"):
            constraint_count(10, bad)


def test_bad_arguments():
    with pytest.raises(ValueError, match="strategy must be one of"):
        select_constraints(cloud(10), fraction=0.5, seed=0, strategy="fancy")
    with pytest.raises(ValueError, match=r"vertices must be \(m, 3\), got \(10, 2\)"):
        select_constraints(np.zeros((10, 2)), fraction=0.5, seed=0)
    with pytest.raises(ValueError, match="count must be in"):
        farthest_points(cloud(10), 11, first=0)


def test_farthest_points_by_hand():
    # Points 0..9 on a line from 0: then 9 (farthest), then 4 (distance 4 to both ends,
    # tied with 5; the first index wins).
    line = np.c_[np.arange(10.0), np.zeros(10), np.zeros(10)]
    np.testing.assert_array_equal(farthest_points(line, 3, first=0), [0, 9, 4])


def test_farthest_points_equal_the_brute_force_definition():
    p = cloud(500, seed=1)
    chosen = [17]
    dist = np.linalg.norm(p - p[17], axis=1)
    for _ in range(39):
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(p - p[chosen[-1]], axis=1))
    np.testing.assert_array_equal(farthest_points(p, 40, first=17), chosen)


def test_even_covers_the_surface_better_than_random():
    # Covering radius on a sphere: the largest distance from a vertex to its nearest
    # constraint. Farthest-point sampling is within a factor 2 of the best possible.
    v = cloud(4000, seed=2)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    radius = {}
    for strategy in ("even", "random"):
        s = select_constraints(v, fraction=0.05, seed=0, strategy=strategy)
        radius[strategy] = cKDTree(v[s]).query(v)[0].max()
    assert radius["even"] < 0.6 * radius["random"]


def test_constraint_list_file(tmp_path):
    path = tmp_path / "s.txt"
    path.write_text("# hand-picked\n7, 3\n 12\n0\n")
    np.testing.assert_array_equal(read_constraint_list(path, 13), [0, 3, 7, 12])


@pytest.mark.parametrize("text, problem", [
    ("1 2 x\n", "must hold integers"),
    ("# nothing\n", "is empty"),
    ("1 13\n", r"must be in 0\.\.12, got 1\.\.13"),
    ("-1 2\n", r"must be in 0\.\.12"),
    ("4 2 4\n", "index 4 is listed more than once"),
])
def test_constraint_list_errors_name_the_file(tmp_path, text, problem):
    path = tmp_path / "s.txt"
    path.write_text(text)
    with pytest.raises(InputError, match=rf"s\.txt: .*{problem}"):
        read_constraint_list(path, 13)
    with pytest.raises(InputError, match="missing.txt: cannot read"):
        read_constraint_list(tmp_path / "missing.txt", 13)
