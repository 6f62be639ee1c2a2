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
