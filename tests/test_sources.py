"""Frame sources: video, folder, glob, single image, conversions, slicing, bad inputs."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.errors import InputError, OptionError
from motionscope.sources import ImageFilesSource, LiveSource, VideoFileSource, open_source, to_bgr8
from motionscope.synthetic import make_sequence, write_video


def test_video_source_yields_all_frames_with_padded_names(pan_video):
    path, seq = pan_video
    with open_source(path) as src:
        assert isinstance(src, VideoFileSource)
        frames = list(src)
    assert [f.index for f in frames] == list(range(len(seq.frames)))
    assert frames[3].name == "00003"
    assert frames[0].image.shape == (120, 160, 3) and frames[0].image.dtype == np.uint8
    # MJPG is lossy but close to the rendered frame.
    assert np.abs(frames[5].image.astype(int) - seq.frames[5].astype(int)).mean() < 8


def test_video_slicing_start_end_step(pan_video):
    path, _ = pan_video
    with open_source(path, start=2, end=9, step=3) as src:
        assert [f.index for f in src] == [2, 5, 8]
        assert src.expected_count() == 3


def test_folder_source_natural_order_and_stems(image_folder):
    # img_10 must come after img_2 (natural sort), names are stems.
    cv2.imwrite(str(image_folder / "img_10.png"), np.zeros((64, 96, 3), np.uint8))
    src = open_source(image_folder)
    assert isinstance(src, ImageFilesSource)
    names = [f.name for f in src]
    assert names == ["img_0", "img_1", "img_2", "img_3", "img_4", "img_5", "img_10"]


def test_names_with_digit_signs_that_are_not_decimal_sort_in_natural_order(image_folder):
    # "²" passes str.isdigit but not int(): the folder's sort raised ValueError.
    for frame in image_folder.glob("img_*.png"):
        frame.rename(image_folder / f"1²{frame.stem[4:]}{frame.suffix}")
    cv2.imwrite(str(image_folder / "1²10.png"), np.zeros((64, 96, 3), np.uint8))
    names = [f.name for f in open_source(image_folder)]
    assert names == ["1²0", "1²1", "1²2", "1²3", "1²4", "1²5", "1²10"]


def test_hidden_files_in_a_folder_are_not_frames(image_folder):
    # A folder copied from a Mac: an AppleDouble file ("._img_0.png", not an image) beside each frame.
    for frame in list(image_folder.glob("img_*.png")):
        (image_folder / f"._{frame.name}").write_bytes(b"\x00\x05\x16\x07 AppleDouble")
    src = open_source(image_folder)
    assert [f.name for f in src] == ["img_0", "img_1", "img_2", "img_3", "img_4", "img_5"]
    assert not src.warnings and not src.skipped_frames


def test_a_file_whose_name_has_glob_characters_is_that_file(pan_video, tmp_path):
    path, seq = pan_video
    odd = tmp_path / "take[2].avi"
    odd.write_bytes(Path(path).read_bytes())
    with open_source(str(odd)) as src:
        assert isinstance(src, VideoFileSource) and len(list(src)) == len(seq.frames)


def test_glob_source_and_step(image_folder):
    src = open_source(str(image_folder / "img_*.png"), step=2)
    assert [f.name for f in src] == ["img_0", "img_2", "img_4"]


def test_conversions_gray_16bit_rgba_float():
    gray = np.full((4, 5), 100, np.uint8)
    assert to_bgr8(gray).shape == (4, 5, 3)
    deep = np.full((4, 5), 65535, np.uint16)
    assert to_bgr8(deep).max() == 255 and to_bgr8(deep).dtype == np.uint8
    rgba = np.zeros((4, 5, 4), np.uint8)
    rgba[..., 2] = 200
    out = to_bgr8(rgba)
    assert out.shape == (4, 5, 3) and out[0, 0, 2] == 200
    assert to_bgr8(np.full((3, 3), 0.5, np.float32))[0, 0, 0] == 127
    assert to_bgr8(np.full((3, 3), 0.5, np.float16))[0, 0, 0] == 127  # any float precision
    assert to_bgr8(np.eye(3, dtype=bool))[0, 0, 0] == 255 and to_bgr8(np.eye(3, dtype=bool))[0, 1, 0] == 0


def test_folder_of_16bit_gray_and_rgba_pngs_reads(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.full((20, 30), 40000, np.uint16))
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((20, 30, 4), np.uint8))
    frames = list(open_source(tmp_path))
    assert [f.image.shape for f in frames] == [(20, 30, 3), (20, 30, 3)]
    assert frames[0].image[0, 0, 0] == 40000 // 257


def test_missing_path_and_empty_folder(tmp_path):
    with pytest.raises(InputError, match="not found"):
        open_source(tmp_path / "nope.mp4")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no images"):
        open_source(tmp_path / "empty")


def test_corrupt_video_file_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"this is not a video" * 100)
    with pytest.raises(InputError):
        src = open_source(bad)
        list(src)


def test_truncated_video_keeps_decoded_frames(tmp_path):
    seq = make_sequence(30, size=(160, 120), motion="pan")
    path = tmp_path / "full.avi"
    write_video(str(path), seq.frames)
    data = path.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    with open_source(cut) as src:
        frames = list(src)
    assert 5 <= len(frames) < 30


def test_unreadable_image_in_folder(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((8, 8, 3), np.uint8))
    (tmp_path / "b.png").write_bytes(b"garbage")
    with pytest.raises(InputError, match="cannot decode image"):
        list(open_source(tmp_path))


def test_bad_slicing_options(image_folder):
    with pytest.raises(OptionError, match="--step"):
        open_source(image_folder, step=0)
    with pytest.raises(OptionError, match="--end"):
        open_source(image_folder, start=4, end=2)


def test_stream_url_that_does_not_answer_is_an_input_error():
    # Port 9 on loopback: nothing listens, the open fails at once.
    with pytest.raises(InputError, match="cannot open stream"):
        LiveSource("http://127.0.0.1:9/stream.mjpg", reconnect=0)


def test_camera_spec_parsing():
    with pytest.raises(InputError, match="camera"):
        open_source("camera:abc")
