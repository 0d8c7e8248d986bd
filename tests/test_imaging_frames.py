"""Lazy frame sources (imaging.frames): formats, bit depths, channels, memory."""

import os
import pickle
import tracemalloc

import cv2
import numpy as np
import pytest

from imaging import frames as FR
from imaging import synthetic as S


def _stack(n=5, shape=(48, 64), dtype=np.uint8, seed=0):
    rng = np.random.default_rng(seed)
    hi = 255 if dtype == np.uint8 else 65535
    return rng.integers(0, hi, (n,) + shape, endpoint=True).astype(dtype)


def test_array_frames_and_channels():
    bgr = np.zeros((3, 8, 8, 3), np.uint8)
    bgr[..., 0], bgr[..., 1], bgr[..., 2] = 10, 20, 200  # B, G, R
    src = FR.ArrayFrames(bgr, fps=50)
    assert len(src) == 3 and src.fps == 50
    assert isinstance(src, FR.FrameSource)
    lum = src.get_frame(0)
    assert lum.shape == (8, 8)
    assert lum[0, 0] == round(0.299 * 200 + 0.587 * 20 + 0.114 * 10)
    assert FR.ArrayFrames(bgr, channel="red").get_frame(1)[0, 0] == 200
    assert FR.ArrayFrames(bgr, channel="blue").get_frame(-1)[0, 0] == 10
    with pytest.raises(IndexError):
        src.get_frame(3)
    with pytest.raises(ValueError, match="channel"):
        FR.ArrayFrames(bgr, channel="uv")
    with pytest.raises(ValueError, match="fps"):
        FR.ArrayFrames(bgr, fps=0)
    assert len(list(src)) == 3


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_image_folder_natural_order_and_bit_depth(tmp_path, dtype):
    st = _stack(12, dtype=dtype)
    for i, f in enumerate(st):
        cv2.imwrite(str(tmp_path / f"img_{i}.png"), f)  # img_10 sorts after img_9
    (tmp_path / "notes.txt").write_text("not an image")
    src = FR.open_frames(tmp_path, fps=20)
    assert isinstance(src, FR.ImageFolderFrames) and len(src) == 12 and src.fps == 20
    for i in (0, 9, 10, 11):
        g = src.get_frame(i)
        assert g.dtype == dtype
        np.testing.assert_array_equal(g, st[i])


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_multipage_tiff(tmp_path, dtype):
    st = _stack(7, dtype=dtype)
    p = tmp_path / "stack.tif"
    assert cv2.imwritemulti(str(p), list(st))
    src = FR.open_frames(p)
    assert isinstance(src, FR.TiffStackFrames) and len(src) == 7 and src.fps is None
    for i in (6, 0, 3):
        np.testing.assert_array_equal(src.get_frame(i), st[i])


def test_video_lossless_random_access_and_pickle(tmp_path):
    st = _stack(20, shape=(64, 80))
    p = tmp_path / "v.avi"
    S.write_video(p, st, fps=25, fourcc="FFV1")
    src = FR.open_frames(p)
    assert isinstance(src, FR.VideoFrames)
    assert len(src) == 20 and src.fps == pytest.approx(25)
    for i in (0, 1, 2, 15, 3, 19):  # sequential and seeking
        np.testing.assert_array_equal(src.get_frame(i), st[i])
    clone = pickle.loads(pickle.dumps(src))
    np.testing.assert_array_equal(clone.get_frame(7), st[7])
    assert FR.open_frames(p, fps=100).fps == 100
    src.close()


def test_open_frames_errors(tmp_path):
    with pytest.raises(ValueError, match="no such"):
        FR.open_frames(tmp_path / "missing.avi")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="no images"):
        FR.open_frames(empty)
    bad = tmp_path / "data.xyz"
    bad.write_bytes(b"1234")
    with pytest.raises(ValueError, match="unsupported format"):
        FR.open_frames(bad)
    corrupt = tmp_path / "corrupt.avi"
    corrupt.write_bytes(os.urandom(4096))
    with pytest.raises(ValueError, match="corrupt|cannot"):
        FR.open_frames(corrupt)
    badtif = tmp_path / "bad.tif"
    badtif.write_bytes(b"II*\x00garbage")
    with pytest.raises(ValueError, match="TIFF|cannot"):
        FR.open_frames(badtif)


def _rss_bytes():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_memory_flat_while_reading_a_long_video(tmp_path):
    """4000 frames (about 200 MB once decoded as BGR): reading them one by one
    keeps the Python-heap peak to a few frames and the RSS growth small."""
    n, shape = 4000, (96, 160)
    base = np.zeros(shape, np.uint8)
    base[:, 60:70] = 200

    def gen():
        for i in range(n):
            f = base.copy()
            f[(i % shape[0]), :] = 255
            yield f
    p = tmp_path / "long.avi"
    S.write_video(p, gen(), fps=100, fourcc="MJPG")
    src = FR.open_frames(p)
    assert len(src) == n
    decoded = n * shape[0] * shape[1] * 3
    for i in range(50):  # warm up the decoder's buffers
        src.get_frame(i)
    rss0 = _rss_bytes()
    tracemalloc.start()
    total = 0
    for i in range(n):
        total += int(src.get_frame(i)[0, 0] >= 0)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    growth = _rss_bytes() - rss0
    assert total == n
    assert peak < 20 * shape[0] * shape[1] * 3 < decoded / 100
    assert growth < 0.1 * decoded
