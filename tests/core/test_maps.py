"""The map reader: every rule and error of the text and JSON formats, and round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qnav_core.base.resources import bundled_maps
from qnav_core.world.maps import (
    DEFAULT_COLOR,
    Map,
    MapError,
    parse_json,
    parse_text,
    read_map,
    to_json,
    to_text,
    write_map,
)


def test_tolerant_text():
    text = (
        "# a map in the wild\n"
        "\tblock 1 1 0   2 2 3   255.000000 0.000000 10   # trailing comment\n"
        "\n"
        "   \n"
        "block 1.5 1.5 0 2.5 2.5 3\n"  # overlaps the first, default colour
        "block -1 4 0 1 5 9 0 0 0\n"  # crosses the boundary
        "BOUNDARY 0 0 0 10 10 5 120 120 120\n"  # not first, with an ignored colour
        "start 0.5 0.5 0.5\n"
        "goal 9 9 4"  # no final newline
    )
    m = parse_text(text, "wild.txt")
    assert np.array_equal(m.boundary, [0, 0, 0, 10, 10, 5])
    assert m.n_blocks == 3
    assert np.array_equal(m.blocks[2], [-1, 4, 0, 1, 5, 9])
    assert np.array_equal(m.colors[0], [255, 0, 10])
    assert np.array_equal(m.colors[1], DEFAULT_COLOR)
    assert np.array_equal(m.start, [0.5, 0.5, 0.5]) and np.array_equal(m.goal, [9, 9, 4])
    assert m.block_lines == (2, 5, 6)
    assert m.block_label(1) == "block 1 (line 5)"


def test_crlf_and_bom():
    m = parse_text("\ufeffboundary 0 0 0 1 1 1\r\nblock 0 0 0 1 1 1\r\n")
    assert m.n_blocks == 1


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("boundary 0 0 0 1 1 1\nblok 0 0 0 1 1 1\n", 2, "unknown keyword 'blok'"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1\n", 2, "needs 6 numbers"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1 1 1 2\n", 2, "got 8"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 x 1\n", 2, "'x' is not a number"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 nan 1\n", 2, "not a finite number"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 inf 1\n", 2, "not a finite number"),
        ("boundary 2 0 0 1 1 1\n", 1, "xmin 2 > xmax 1"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 1 1 1 1\n", 2, "zero volume"),
        ("boundary 0 0 0 0 1 1\n", 1, "zero volume"),
        ("block 0 0 0 1 1 1\nblock 0 0 0 2 2 2\n", 2, "no boundary"),
        ("boundary 0 0 0 1 1 1\nboundary 0 0 0 2 2 2\n", 2, "first is on line 1"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1 1 256 0 0\n", 2, "colour 256 out of range"),
        ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1 1 -1 0 0\n", 2, "out of range"),
        ("", 1, "empty map"),
        ("# only a comment\n\n", 2, "empty map"),
        ("boundary 0 0 0 1 1 1\nstart 0 0\n", 2, "start needs 3 numbers"),
        ("boundary 0 0 0 1 1 1\ngoal 1 1 1\ngoal 1 1 1\n", 3, "second goal"),
        ("boundary 0 0 0 1 1 1\nmargin -0.1\n", 2, "negative"),
    ],
)
def test_text_errors(text, line, needle):
    with pytest.raises(MapError) as info:
        parse_text(text, "bad.txt")
    err = info.value
    assert err.line == line
    assert needle in str(err)
    assert str(err).startswith(f"bad.txt:{line}: ")
    assert "\n" not in str(err)


def test_binary_and_missing_files(tmp_path):
    binary = tmp_path / "map.txt"
    binary.write_bytes(b"boundary 0 0 0 1 1 1\n\x00\x01\x02")
    with pytest.raises(MapError, match=r"map.txt:2: not a text file"):
        read_map(binary)
    latin = tmp_path / "latin.txt"
    latin.write_bytes(b"boundary 0 0 0 1 1 1\n# caf\xe9\n")
    with pytest.raises(MapError, match=r"latin.txt:2: not a text file"):
        read_map(latin)
    with pytest.raises(MapError, match="no such file"):
        read_map(tmp_path / "nope.txt")
    with pytest.raises(MapError, match="is a directory"):
        read_map(tmp_path)


def test_json_world():
    text = json.dumps(
        {
            "bounds": {"extents": [0, 10, -1, 5, 0, 3]},
            "blocks": [
                {"extents": [1, 2, 0, 1, 0, 3], "color": [1, 0.5, 0]},
                {"extents": [3, 4, 0, 1, 0, 1]},
            ],
            "start": [0.5, 0, 1],
            "goal": [9, 4, 2],
            "margin": 0.3,
        }
    )
    m = parse_json(text, "w.json")
    assert np.array_equal(m.boundary, [0, -1, 0, 10, 5, 3])
    assert np.array_equal(m.blocks[0], [1, 0, 0, 2, 1, 3])
    assert np.allclose(m.colors[0], [255, 127.5, 0])
    assert np.array_equal(m.colors[1], DEFAULT_COLOR)
    assert m.margin == 0.3 and np.array_equal(m.goal, [9, 4, 2])


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ("[1, 2]", "must be an object"),
        ('{"blocks": []}', "no 'bounds'"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0]}}', "bounds.extents: expected a list of 6"),
        ('{"bounds": {"extents": [1, 0, 0, 1, 0, 1]}}', "xmin 1 > xmax 0"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "blocks": [{"extents": [0, 1, 0, 1, 0, NaN]}]}',
         "blocks[0].extents: nan is not a finite"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "blocks": [{"extents": [0, 1, 0, 1, 0, 1],'
         ' "color": [2, 0, 0]}]}', "colour 2 out of range 0-1"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0, 1]}, "bounds": {"extents": [0, 2, 0, 1, 0, 1]}}',
         "duplicate key 'bounds'"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0, true]}}', "True is not a finite"),
        ('{"bounds": {"extents": [0, 1, 0, 1, 0, 1e999]}}', "not a finite"),
    ],
)
def test_json_errors(data, needle):
    with pytest.raises(MapError) as info:
        parse_json(data, "w.json")
    assert needle in str(info.value)
    assert str(info.value).startswith("w.json")


def test_json_syntax_error_has_line():
    with pytest.raises(MapError) as info:
        parse_json('{\n "bounds": {\n  "extents": [0, 1,, 0]\n }\n}', "w.json")
    assert info.value.line == 3


@st.composite
def maps(draw):
    finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)

    def box():
        lo = np.array([draw(finite) for _ in range(3)])
        size = np.array([draw(st.floats(1e-3, 1e2)) for _ in range(3)])
        return np.r_[lo, lo + size]

    n = draw(st.integers(0, 6))
    blocks = np.array([box() for _ in range(n)]).reshape(-1, 6)
    colors = np.array([[draw(st.floats(0, 255)) for _ in range(3)] for _ in range(n)]).reshape(-1, 3)
    point = st.none() | st.lists(finite, min_size=3, max_size=3)
    margin = draw(st.none() | st.floats(0, 5))
    return Map(box(), blocks, colors, draw(point), draw(point), margin)


@given(maps())
@settings(max_examples=150, deadline=None)
def test_round_trip_both_formats(m):
    assert parse_text(to_text(m)) == m
    assert parse_json(to_json(m)) == m


def test_bundled_maps_round_trip():
    for path in bundled_maps():
        m = read_map(path)
        assert parse_text(to_text(m)) == m
        assert parse_json(to_json(m)) == m


def test_write_never_overwrites(tmp_path):
    m = parse_text("boundary 0 0 0 1 1 1\n")
    target = write_map(m, tmp_path / "m.json")
    assert read_map(target) == m
    with pytest.raises(FileExistsError):
        write_map(m, target)
    write_map(m, target, overwrite=True)


_WORDS = ["boundary", "block", "start", "goal", "margin", "#", "0", "1", "-2.5", "1e3", "nan",
          "255.000000", "x", "\t", "\n", "  ", "{", "}", "[", "]", ",", '"extents"', ":"]


@given(st.lists(st.sampled_from(_WORDS), max_size=60).map(" ".join))
@settings(max_examples=400, deadline=None)
def test_random_token_soup_is_map_or_maperror(text):
    for parse in (parse_text, parse_json):
        try:
            assert isinstance(parse(text), Map)
        except MapError:
            pass


@given(st.binary(max_size=200), st.integers(0, 400), st.sampled_from([".txt", ".json"]))
@settings(max_examples=300, deadline=None)
def test_mutated_files_are_map_or_maperror(tmp_path_factory, junk, cut, suffix):
    base = (bundled_maps()[0].read_bytes()[:400])
    data = base[:cut] + junk + base[cut:]
    path = tmp_path_factory.mktemp("m") / f"m{suffix}"
    path.write_bytes(data)
    try:
        assert isinstance(read_map(path), Map)
    except MapError as err:
        assert "\n" not in str(err)


def test_corners_out_of_order_are_the_box_they_span(tmp_path):
    # A block is two opposite corners: given out of order on one axis, it is still that box.
    text = "boundary 0 0 0 10 10 10\n# a comment\nblock 6 0 0 4 1 1\nblock 1 1 1 2 2 2\n"
    m = parse_text(text, "swap.txt")
    assert np.array_equal(m.blocks[0], [4, 0, 0, 6, 1, 1])
    assert m.notes == ("swap.txt:3: block: xmin 6 > xmax 4: read as the box its two corners span",)
    with pytest.raises(MapError, match=r"swap.txt:3: block: xmin 6 > xmax 4.*--strict"):
        parse_text(text, "swap.txt", strict=True)
    world = {"bounds": {"extents": [0, 10, 0, 10, 0, 10]},
             "blocks": [{"extents": [1, 2, 5, 3, 0, 1]}]}
    m = parse_json(json.dumps(world), "w.json")
    assert np.array_equal(m.blocks[0], [1, 3, 0, 2, 5, 1])
    assert "blocks[0].extents: ymin 5 > ymax 3" in m.notes[0]
    path = tmp_path / "swap.txt"
    path.write_text(text)
    assert read_map(path).notes and np.array_equal(read_map(path).blocks[0], [4, 0, 0, 6, 1, 1])
    with pytest.raises(MapError, match="--strict"):
        read_map(path, strict=True)


def test_json_keys_qnav_does_not_read_are_left_out_with_one_note():
    world = {"bounds": {"extents": [0, 10, 0, 10, 0, 10]}, "resolution": [0.25, 0.25, 0.25],
             "margin": 0.3, "expected_path_length": 12.5, "notes": "by hand",
             "blocks": [{"extents": [1, 2, 1, 2, 0, 1], "name": "a"},
                        {"extents": [3, 4, 3, 4, 0, 1], "name": "b", "tag": 1}],
             "start": [0.5, 0.5, 0.5], "goal": [9, 9, 9]}
    m = parse_json(json.dumps(world), "w.json")
    assert m.notes == (
        "w.json: left out of the world: keys 'expected_path_length', 'notes', 'resolution'"
        " (qnav reads bounds, blocks, start, goal, margin)",
        "w.json: left out of the blocks: 'name' (in 2 blocks), 'tag' (in 1 block)"
        " (qnav reads extents, color)",
    )
    assert m.margin == 0.3 and m.n_blocks == 2 and np.array_equal(m.goal, [9, 9, 9])
    with pytest.raises(MapError, match="left out of the world.*--strict"):
        parse_json(json.dumps(world), "w.json", strict=True)
    # A key given twice is an error (which one would the author mean?), at any depth.
    with pytest.raises(MapError, match="duplicate key 'extents'"):
        parse_json('{"bounds": {"extents": [0, 1, 0, 1, 0, 1], "extents": [0, 2, 0, 2, 0, 2]}}')
