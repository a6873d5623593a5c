"""The one reader of input files (steradian/inputfiles.py): regular files only, after links are
resolved, and never more than the stated number of bytes, whatever the file claims."""

from __future__ import annotations

import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from steradian.errors import SteradianError
from steradian.inputfiles import read_bounded


def test_a_regular_file_is_read_whole(tmp_path):
    p = tmp_path / "f.txt"
    p.write_bytes(b"abc\n")
    assert read_bounded(p, "test file", 4) == b"abc\n"  # exactly at the bound: allowed


@pytest.mark.parametrize("target", ["/dev/zero", "/dev/urandom"])
def test_a_link_to_an_endless_device_is_refused_without_reading(tmp_path, target):
    # The device claims st_size 0; a size check alone let the old reader run until memory ran out.
    link = tmp_path / "lamp.ies"
    link.symlink_to(target)
    with pytest.raises(SteradianError, match="is a character device, not a regular file"):
        read_bounded(link, "luminaire file", 1 << 20)


def test_a_fifo_is_refused_and_nothing_blocks(tmp_path):
    # No writer ever comes: an open() would block forever, so the refusal must come before it.
    fifo = tmp_path / "lamp.ldt"
    os.mkfifo(fifo)
    with pytest.raises(SteradianError, match="is a FIFO"):
        read_bounded(fifo, "luminaire file", 100)


@settings(max_examples=40, deadline=None)
@given(data=st.binary(max_size=64), bound=st.integers(min_value=0, max_value=64))
def test_the_bound_is_exact(tmp_path_factory, data, bound):
    p = tmp_path_factory.mktemp("b") / "f"
    p.write_bytes(data)
    if len(data) <= bound:
        assert read_bounded(p, "file", bound) == data
    else:
        with pytest.raises(SteradianError, match=f"too large \\(over {bound} bytes\\); allowed: at most {bound} bytes"):
            read_bounded(p, "file", bound)
