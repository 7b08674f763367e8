"""models.anatomy.stl_file: binary and ASCII STL read by us, each fault named."""

import struct

import numpy as np
import pytest

from larynx_sim.models.anatomy.stl_file import read_stl, stl_mesh
from larynx_sim.models.errors import InputFileError

TRIANGLES = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1.5]]], float)


def binary(corners: np.ndarray, promised: int | None = None, header: bytes = b"\0" * 80) -> bytes:
    body = b"".join(np.zeros(3, "<f4").tobytes() + c.astype("<f4").tobytes() + b"\0\0" for c in corners)
    return header + struct.pack("<I", len(corners) if promised is None else promised) + body


def ascii_stl(corners: np.ndarray) -> bytes:
    facets = "".join("facet normal 0 0 1\n outer loop\n" + "".join(f"  vertex {x} {y} {z}\n" for x, y, z in c)
                     + " endloop\nendfacet\n" for c in corners)
    return f"solid part\n{facets}endsolid part\n".encode("ascii")


def test_binary_and_ascii_give_the_same_corners():
    np.testing.assert_array_equal(read_stl(binary(TRIANGLES), "b.stl"), TRIANGLES)
    np.testing.assert_array_equal(read_stl(ascii_stl(TRIANGLES), "a.stl"), TRIANGLES)
    # 'solid' in a binary header is still binary when the size matches its count
    np.testing.assert_array_equal(read_stl(binary(TRIANGLES, header=b"solid exporter".ljust(80, b" ")), "s.stl"),
                                  TRIANGLES)
    vertices, faces = stl_mesh(TRIANGLES)
    assert vertices.shape == (6, 3) and faces.tolist() == [[0, 1, 2], [3, 4, 5]]


@pytest.mark.parametrize("data, match", [
    (binary(TRIANGLES, promised=1), r"header promises 1 triangles \(134 bytes\), the file has 184 bytes, 2 "),
    (binary(TRIANGLES, promised=0), r"header promises 0 triangles .* 2 triangles' worth"),
    (binary(TRIANGLES, promised=5), r"is a truncated binary STL: header promises 5 triangles \(334 bytes\)"),
    (binary(TRIANGLES[:0]), r"is a binary STL with 0 triangles"),
    (b"\0" * 40, r"is truncated: 40 bytes, a binary STL needs at least 84"),
    (b"my notes\n", r"is text but not an ASCII STL"),
    (b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 1 2\n", r"line 4: 'vertex 1 2' is not 'vertex x y z'"),
    (b"solid x\nrandom words\nendsolid\n", r"line 2: expected 'facet', found 'random words'"),
    (b"solid x\nfacet \xff normal\n", r"line 2: byte 0xff is not ASCII"),
    (b"solid x\nfacet normal 0 0 1\n outer loop\n", r"ends inside a facet"),
    (b"solid x\n", r"ends without an 'endsolid' line"),
    (b"solid x\nendsolid x\n", r"is an ASCII STL with 0 triangles"),
])
def test_every_fault_is_named(data, match):
    with pytest.raises(InputFileError, match=r"mesh file 'f.stl'.*" + match):
        read_stl(data, "f.stl")
