import numpy as np
from scipy.ndimage import distance_transform_edt

from cagetrack.synth import ragged_silhouette


def person(height=600, width=800):
    """A figure standing in the image, half its height: a head, a torso, two arms held
    away from it and two legs, limbs 24 pixels wide."""
    y, x = np.mgrid[:height, :width]
    head = (x - 400) ** 2 + (y - 165) ** 2 <= 22 ** 2
    torso = ((x - 400) / 45.0) ** 2 + ((y - 250) / 70.0) ** 2 <= 1
    arms = (np.abs(np.abs(x - 400) - 75) <= 12) & (y >= 200) & (y <= 330)
    shoulders = (np.abs(x - 400) <= 75) & (np.abs(y - 205) <= 10)
    legs = (np.abs(np.abs(x - 400) - 22) <= 12) & (y >= 300) & (y <= 450)
    return head | torso | arms | shoulders | legs


def test_only_the_outline_changes_both_ways():
    mask = person()
    ragged = ragged_silhouette(mask, np.random.default_rng(0))
    changed = ragged != mask
    added, bitten = ragged & ~mask, mask & ~ragged
    assert added.sum() > 0 and bitten.sum() > 0
    # Distance of every pixel from the outline: the largest disc, 1.2 % of 800 pixels
    # (9), centred at most a pixel off it.
    far = np.minimum(distance_transform_edt(mask), distance_transform_edt(~mask))
    assert far[changed].max() <= 9 + 1.5


def test_a_few_percent_of_a_person_is_wrong_and_the_seed_decides():
    mask = person()
    shares = [(ragged_silhouette(mask, np.random.default_rng(s)) != mask).sum() / mask.sum()
              for s in range(3)]
    assert all(0.02 < s < 0.10 for s in shares), shares      # a few per cent
    np.testing.assert_array_equal(ragged_silhouette(mask, np.random.default_rng(1)),
                                  ragged_silhouette(mask, np.random.default_rng(1)))
    assert not np.array_equal(ragged_silhouette(mask, np.random.default_rng(1)),
                              ragged_silhouette(mask, np.random.default_rng(2)))


def test_an_empty_silhouette_stays_empty_and_small_images_work():
    empty = np.zeros((120, 160), bool)
    assert not ragged_silhouette(empty, np.random.default_rng(0)).any()
    small = person()[::5, ::5]
    assert ragged_silhouette(small, np.random.default_rng(0)).shape == small.shape
