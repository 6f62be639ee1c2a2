"""skyeye_core.labels.downsample_labels: 2x2 majority with known answers."""

import numpy as np
import pytest

from skyeye_core.labels import downsample_labels


def test_majority_ignore_does_not_vote_ties_go_to_the_lowest_id():
    lab = np.array([
        [1, 1, 7, 3],
        [1, 2, 3, 7],
        [255, 255, 255, 4],
        [255, 255, 255, 255],
    ], dtype=np.uint8)
    out = downsample_labels(lab, 2)
    assert out.dtype == np.uint8 and out.shape == (2, 2)
    assert out.tolist() == [[1, 3], [255, 4]]  # 3 vs 7 tie -> 3; all-ignore block stays 255


def test_shape_must_divide():
    with pytest.raises(ValueError, match="not divisible by 2"):
        downsample_labels(np.zeros((3, 4), np.uint8), 2)


def _reference(labels, f, ignore=255):
    z, x = labels.shape
    out = np.full((z // f, x // f), ignore, np.uint8)
    for r in range(z // f):
        for c in range(x // f):
            vals = [int(v) for v in labels[r * f:(r + 1) * f, c * f:(c + 1) * f].ravel() if v != ignore]
            if vals:
                out[r, c] = min(set(vals), key=lambda v: (-vals.count(v), v))
    return out


@pytest.mark.parametrize("factor", [1, 2, 3, 5])
def test_vectorised_and_per_class_votes_agree_with_a_plain_reference(factor):
    rng = np.random.default_rng(factor)
    lab = rng.choice(np.array([0, 1, 2, 9, 255], np.uint8), size=(factor * 12, factor * 10), p=[.3, .2, .1, .1, .3])
    assert np.array_equal(downsample_labels(lab, factor), _reference(lab, factor))
    assert np.array_equal(downsample_labels(lab.astype(np.int64), factor), _reference(lab, factor))  # per-class path
