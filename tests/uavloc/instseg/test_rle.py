"""The runtime's numpy COCO RLE against pycocotools."""

from __future__ import annotations

import numpy as np
import pytest
from pycocotools import mask as mask_utils

from uavloc.errors import InputError
from uavloc.instseg.rle import decode, encode


@pytest.mark.parametrize("seed", range(4))
def test_matches_pycocotools(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((37, 53)) < [0.0, 0.05, 0.5, 1.0][seed]
    if seed == 1:
        mask[0, 0] = True  # starts with a foreground run: counts begin with 0
    rle = encode(mask)
    ref = mask_utils.frPyObjects(rle, *rle["size"])
    np.testing.assert_array_equal(mask_utils.decode(ref).astype(bool), mask)
    np.testing.assert_array_equal(decode(rle), mask)
    assert mask_utils.area(ref) == mask.sum()


def test_bad_rle():
    with pytest.raises(InputError):
        decode({"size": [2, 2], "counts": [1, 1]})
    with pytest.raises(InputError):
        encode(np.zeros((2, 2, 2)))
