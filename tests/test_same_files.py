"""The byte-comparison helper of the tests (tests/same_files.py) says which file differs and
how, in one line, instead of printing the files."""

import numpy as np
import pytest

from leather_warp import io
from same_files import assert_same_files, differences, digest


def test_a_difference_is_named_with_its_rows_and_the_pixels_that_match_are_told_apart(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    img = np.tile(np.arange(64, dtype=np.uint8), (32, 1))
    for folder in (a, b):
        io.write_png(folder / "same.png", img)
        (folder / "params.toml").write_text("seed = 1\n")
    other = img.copy()
    other[20, 5] += 3
    io.write_png(a / "pixel.png", img)
    io.write_png(b / "pixel.png", other)
    io.write_png(a / "encoding.png", img, text={"note": "one"})  # same pixels, other bytes
    io.write_png(b / "encoding.png", img, text={"note": "two"})
    assert_same_files(a, b, ["same.png", "params.toml"])
    text = differences(a, b)
    assert text.count(";") >= 2 and "same.png" not in text and "params.toml" not in text
    assert "pixel.png" in text and "1 of 32 rows (rows 20…20), 1 values, largest difference 3" in text
    assert "encoding.png" in text and "decoded pixels equal" in text and "tEXt chunk 0" in text
    with pytest.raises(AssertionError) as failure:
        assert_same_files(a, b)
    assert len(str(failure.value).splitlines()) <= 3 and len(str(failure.value)) < 1000
    assert digest(a)["same.png"] == digest(b)["same.png"] and digest(a)["pixel.png"] != digest(b)["pixel.png"]


def test_a_missing_file_is_named(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    (tmp_path / "a" / "x.txt").write_text("x")
    assert differences(tmp_path / "a", tmp_path / "b") == f"x.txt: present in {tmp_path / 'a'}, missing in {tmp_path / 'b'}"
