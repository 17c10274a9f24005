import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rtiacq.core.geometry import (
    angle_between_deg,
    angles_from_direction,
    direction_from_angles,
    image_to_scene_vector,
    uv_to_xy,
    xy_to_uv,
)


def test_axes():
    assert np.allclose(direction_from_angles(0, 0), [1, 0, 0])
    assert np.allclose(direction_from_angles(90, 0), [0, 1, 0])  # from the image top
    assert np.allclose(direction_from_angles(123, 90), [0, 0, 1])
    az, el = angles_from_direction(np.array([0.0, -1.0, 1.0]))
    assert abs(az - 270) < 1e-12 and abs(el - 45) < 1e-12


@given(st.floats(0, 359.999), st.floats(-89.9, 89.9))
def test_angles_round_trip(az, el):
    d = direction_from_angles(az, el)
    assert abs(np.linalg.norm(d) - 1) < 1e-12
    az2, el2 = angles_from_direction(d)
    assert abs(el2 - el) < 1e-9
    assert min(abs(az2 - az), 360 - abs(az2 - az)) < 1e-7


def test_angle_between_small_and_rowwise():
    a = np.array([[0, 0, 1.0], [1, 0, 0]])
    b = np.array([direction_from_angles(0, 90 - 1e-6), [-1, 0, 0]])
    ang = angle_between_deg(a, b)
    assert ang.shape == (2,)
    assert abs(ang[0] - 1e-6) < 1e-9 and abs(ang[1] - 180) < 1e-12


def test_uv_xy():
    size = (101, 51)
    x, y = uv_to_xy(0, 0, size)
    assert (x, y) == (-50, 25)  # top-left pixel centre: left and up
    u, v = xy_to_uv(*uv_to_xy(3.25, 7.5, size, mm_per_px=0.1), size, mm_per_px=0.1)
    assert abs(u - 3.25) < 1e-12 and abs(v - 7.5) < 1e-12
    assert np.allclose(image_to_scene_vector([1, 2, 3]), [1, -2, 3])
