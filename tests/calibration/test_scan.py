"""Stack scans: the registered view (INTERFACES.md §2) and the memory budget of the full-resolution gray."""

from __future__ import annotations

import numpy as np

from calibration.scan import registered_view, scan_frames


def _textured(h: int, w: int, seed: int = 0) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 3.0)
    base = 0.1 + 0.8 * (base - base.min()) / (base.max() - base.min())
    return base


def _shifted(img: np.ndarray, du: float, dv: float) -> np.ndarray:
    """Content at (u, v) of ``img`` moved to (u + du, v + dv)."""
    import cv2

    m = np.float32([[1, 0, du], [0, 1, dv]])
    return cv2.warpAffine(img, m, img.shape[::-1], flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REFLECT)


def test_registered_view_undoes_the_drift():
    h, w = 240, 320
    base = _textured(h, w)
    shifts = np.array([[0.0, 0.0], [7.25, -3.5], [-12.75, 9.0], [0.4, 0.6]])
    native = [np.rint(np.clip(_shifted(base, du, dv), 0, 1) * 65535).astype(np.uint16)
              for du, dv in shifts]
    scan = scan_frames(lambda i: native[i], len(native), encoding="linear")
    view = registered_view(scan, shifts)
    box = (40, 40, 280, 200)
    crops = view.crop_stack(box).astype(np.float64) / 65535
    ref = base[40:200, 40:280]
    err = np.abs(crops - ref[None])[:, 2:-2, 2:-2]
    # bilinear resampling of a 3 px-blurred texture: errors of a few 1e-3 at most
    assert err.max() <= 0.01 and err.mean() <= 0.002
    one = view.crop_linear(2, box)
    assert np.allclose(one, crops[2], atol=1e-6)
    # the reduced stack is registered too: every frame close to the first
    red = view.reduced
    d = np.abs(red[1:] - red[:1])[:, 10:-10, 10:-10]
    assert d.mean() <= 0.003


def test_zero_shifts_give_the_stack_as_decoded():
    base = _textured(64, 80, seed=1)
    native = [np.rint(base * 255).astype(np.uint8)] * 3
    scan = scan_frames(lambda i: native[i], 3, encoding="srgb")
    view = registered_view(scan, np.zeros((3, 2)))
    box = (5, 6, 70, 50)
    assert np.array_equal(view.crop_stack(box), scan.crop_stack(box))


def test_over_budget_gray_is_memory_mapped_and_identical():
    h, w = 120, 160
    native = [np.rint(_textured(h, w, seed=k) * 65535).astype(np.uint16) for k in range(3)]
    in_memory = scan_frames(lambda i: native[i], 3, encoding="linear")
    mapped = scan_frames(lambda i: native[i], 3, encoding="linear", memory_budget_bytes=1000)
    assert not isinstance(in_memory.gray, np.memmap)
    assert isinstance(mapped.gray, np.memmap)
    assert np.array_equal(np.asarray(mapped.gray), np.asarray(in_memory.gray))
    assert np.array_equal(mapped.reduced, in_memory.reduced)
    box = (10, 20, 90, 100)
    assert np.array_equal(mapped.crop_linear(2, box), in_memory.crop_linear(2, box))


def test_default_budget_is_positive_and_capped():
    from calibration.scan import default_memory_budget_bytes

    b = default_memory_budget_bytes()
    assert 0 < b <= 4 * 1024**3


def test_jpeg_stacks_are_scanned_from_their_luma(tmp_path):
    """A folder of JPEGs is decoded straight to luma (read_gray); PNGs and an MLIC in memory
    keep the RGB reader, whose gray scan_frames takes itself: both scans agree within one
    code value where nothing clips."""
    from calibration.scan import frame_source, gray_reader
    from rtiacq.core.imageio import read_gray
    from rtiacq.core.imagewrite import write_image

    frames = [np.rint(_textured(48, 64, seed=k) * 255).astype(np.uint8) for k in range(3)]
    for ext in ("jpg", "png"):
        paths = []
        for k, f in enumerate(frames):
            paths.append(tmp_path / f"f{k}.{ext}")
            rgb = np.stack([f, f // 2, f // 3], axis=2)
            write_image(paths[-1], rgb)
        _names, spaths, reader, enc = frame_source(paths)
        read = gray_reader(paths, spaths, reader)
        assert (read is reader) == (ext == "png")
        scan = scan_frames(read, 3, encoding=enc)
        via_rgb = scan_frames(reader, 3, encoding=enc)
        if ext == "jpg":
            assert np.array_equal(scan.gray[1], read_gray(paths[1]))
        d = np.abs(scan.gray.astype(int) - via_rgb.gray)
        assert d.max() <= 1, d.max()


def test_populated_store_is_a_writable_array():
    """populated_empty maps big arrays' pages at once (MAP_POPULATE where Linux has it):
    the result is an ordinary writable array of the shape and type asked, small or big."""
    from calibration.scan import populated_empty

    for shape, dtype in (((3, 4, 5), np.uint16), ((2, 4096, 8192), np.uint8)):
        a = populated_empty(shape, dtype)
        assert a.shape == shape and a.dtype == dtype and a.flags.writeable
        a[-1, -1, -1] = 7
        a[0] = 3
        assert a[-1, -1, -1] == 7 and int(a[0].sum()) == 3 * a[0].size
