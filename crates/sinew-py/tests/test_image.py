"""sinew.warp_image and sinew.bone_heat: properties with hand-computed answers, bad input."""

import numpy as np
import pytest

import sinew


def checker(h=48, w=64):
    y, x = np.mgrid[0:h, 0:w]
    img = np.zeros((h, w, 4), np.uint8)
    img[..., 0] = (x * 4) % 256
    img[..., 1] = (y * 5) % 256
    img[..., 2] = ((x // 8 + y // 8) % 2) * 255
    img[..., 3] = 255
    return img


HANDLES = np.array([[10.0, 10.0], [50.0, 12.0], [30.0, 40.0]], np.float32)


@pytest.mark.parametrize("method", ["rigid", "similarity", "affine"])
def test_warp_identity_keeps_the_image(method):
    img = checker()
    out = sinew.warp_image(img, HANDLES, HANDLES, method)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert not out.flags.owndata and not isinstance(out.base, np.ndarray)
    # Interior pixels are resampled at their own centres (bilinear, to rounding).
    assert np.abs(out[2:-2, 2:-2].astype(int) - img[2:-2, 2:-2].astype(int)).max() <= 2


def test_warp_translation_moves_pixels():
    img = checker()
    out = sinew.warp_image(img, HANDLES, HANDLES + [4.0, 0.0], "rigid")
    # Every handle moved by +4 px in x: a pure translation, so out[y, x] = img[y, x - 4].
    diff = np.abs(out[4:-4, 8:-4].astype(int) - img[4:-4, 4:-8].astype(int))
    assert diff.max() <= 1
    buf = np.zeros_like(img)
    assert sinew.warp_image(img, HANDLES, HANDLES + [4.0, 0.0], "rigid", out=buf) is buf
    np.testing.assert_array_equal(buf, out)


def test_warp_bad_input():
    img = checker()
    with pytest.raises(TypeError, match="uint8"):
        sinew.warp_image(img.astype(np.float32), HANDLES, HANDLES)
    with pytest.raises(ValueError, match=r"shape \[H, W, 4\]"):
        sinew.warp_image(img[..., :3], HANDLES, HANDLES)
    with pytest.raises(ValueError, match=r"src_handles must have shape \[N, 2\]"):
        sinew.warp_image(img, np.zeros((3, 3), np.float32), HANDLES)
    with pytest.raises(ValueError, match="not a finite number"):
        sinew.warp_image(img, HANDLES, np.array([[np.nan, 1], [2, 2], [3, 9]], np.float32))
    with pytest.raises(ValueError, match="unknown MLS method"):
        sinew.warp_image(img, HANDLES, HANDLES, "bilinear")
    with pytest.raises(ValueError, match="3 points but dst_handles has 2"):
        sinew.warp_image(img, HANDLES, HANDLES[:2])


def box(x0, x1, n=8, r=0.2):
    """A closed box mesh along x from x0 to x1 (n segments), half-width r."""
    pts, tris = [], []
    for i in range(n + 1):
        x = x0 + (x1 - x0) * i / n
        pts += [[x, -r, -r], [x, r, -r], [x, r, r], [x, -r, r]]
    for i in range(n):
        a, b = 4 * i, 4 * (i + 1)
        for k in range(4):
            k2 = (k + 1) % 4
            tris += [[a + k, b + k, b + k2], [a + k, b + k2, a + k2]]
    last = 4 * n
    tris += [[0, 2, 1], [0, 3, 2], [last, last + 1, last + 2], [last, last + 2, last + 3]]
    return np.array(pts, np.float32), np.array(tris, np.int64)


def test_bone_heat_weights_partition_and_follow_the_bones():
    pos, tri = box(-0.2, 2.2)
    joints = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], np.float32)
    w = sinew.bone_heat(pos, tri, joints, [-1, 0, 1])
    assert w.shape == (len(pos), 3) and w.dtype == np.float64
    assert not w.flags.owndata
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-9)
    assert (w >= -1e-12).all()
    # The end near the root follows joint 0, the middle ring (x = 1) is shared by the bones
    # meeting there, the far end is not joint 0's.
    assert (w[pos[:, 0] < 0.0].argmax(1) == 0).all()
    assert (w[pos[:, 0] > 2.1][:, 0] < 0.05).all()


def test_bone_heat_bad_input():
    pos, tri = box(0, 1)
    joints = np.zeros((2, 3), np.float32)
    with pytest.raises(TypeError, match="integer"):
        sinew.bone_heat(pos, tri.astype(np.float32), joints, [-1, 0])
    with pytest.raises(ValueError, match="parents has 1 entries"):
        sinew.bone_heat(pos, tri, joints, [-1])
    with pytest.raises(ValueError, match=r"parents\[1\] is 5"):
        sinew.bone_heat(pos, tri, joints, [-1, 5])
    bad = tri.copy()
    bad[0, 0] = 999
    with pytest.raises(ValueError):
        sinew.bone_heat(pos, bad, np.array([[0, 0, 0], [1, 0, 0]], np.float32), [-1, 0])
    with pytest.raises(ValueError, match="positions must have shape"):
        sinew.bone_heat(pos[:, :2], tri, joints, [-1, 0])
