import numpy as np
import pytest

from xbg.dataset.image import depth_m_to_mm, depth_unit, resize_crop_depth, resize_crop_rgb


def test_resize_crop_realsense_frame_to_224() -> None:
    img = np.zeros((480, 640, 3), np.uint8)
    img[:, :320, 0] = 255  # left half red
    img[:, 320:, 2] = 255  # right half blue
    out = resize_crop_rgb(img, 224)
    assert out.shape == (224, 224, 3) and out.dtype == np.uint8
    # 640x480 -> 298x224 then centre crop of 224 columns: the colour split stays centred.
    assert out[100, 10].tolist() == [255, 0, 0] and out[100, 213].tolist() == [0, 0, 255]


def test_crop_keeps_the_centre_of_a_tall_image() -> None:
    img = np.zeros((400, 200, 3), np.uint8)
    img[190:210, 95:105] = 200
    out = resize_crop_rgb(img, 100)
    assert out.shape == (100, 100, 3)
    assert out[50, 50, 0] > 150 and out[5, 5, 0] == 0


def test_depth_units_and_clamp() -> None:
    mm = resize_crop_depth(np.full((480, 640), 2500, np.uint16), 64)
    assert mm.dtype == np.uint16 and np.all(mm == 2500)
    unit = depth_unit(np.array([0, 2000, 4000, 9000], np.uint16))
    np.testing.assert_allclose(unit, [0.0, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(depth_unit(np.array([3000], np.uint16), clamp_mm=6000), [0.5])
    assert depth_m_to_mm(np.array([1.2345, np.nan, np.inf, 70.0])).tolist() == [1234, 0, 0, 65535]


def test_wrong_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="uint8"):
        resize_crop_rgb(np.zeros((10, 10, 4), np.uint8))
    with pytest.raises(ValueError, match="depth"):
        resize_crop_depth(np.zeros((10, 10, 3), np.uint16))
