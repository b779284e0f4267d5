"""Writes one small mesh in every format that specunion reads.

The shape is a bumpy hemisphere on a polar grid: a triangle fan around the pole and rings of quads
below it, open at the equator. Its coordinates are rounded to a 1e-3 grid so that every text format
prints them exactly and the Rust test can sort corners robustly (see io/mod.rs).

Third-party writers are used where one exists: meshio (OBJ, ascii and little-endian PLY, keeping the
quads) and trimesh (STL, GLB). Big-endian PLY, OFF (meshio's OFF writer keeps only triangles) and the
.gltf with a node hierarchy and a data-URI buffer are written here by hand.

Deterministic: no randomness; the timestamp meshio writes into its header comment is removed.
Generated with numpy 2.4.6, meshio 5.3.5, trimesh 5.2.5:

    pip install numpy meshio trimesh
    python tests/data/formats/make_formats.py
"""

from __future__ import annotations

import base64
import json
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent
MAX_BYTES = 100_000


@dataclass(frozen=True)
class Config:
    rings: int = 8  # quad rings below the pole fan (the first ring bounds the fan)
    sectors: int = 32  # vertices per ring
    bump: float = 0.06  # relative amplitude of the radial bumps
    grid: int = 3  # coordinates are rounded to this many decimals


@dataclass(frozen=True)
class Shape:
    points: np.ndarray  # (n, 3) float64
    triangles: np.ndarray  # (t, 3) int32: the pole fan
    quads: np.ndarray  # (q, 4) int32: the rings

    def polygons(self) -> list[list[int]]:
        """Triangles first, then quads: the order meshio writes them in."""
        return [list(map(int, f)) for f in self.triangles] + [list(map(int, f)) for f in self.quads]

    def triangulated(self) -> np.ndarray:
        """The fan triangulation (0, i, i + 1) of every polygon, as the Rust test computes it."""
        tris = [f[:1] + f[i : i + 2] for f in self.polygons() for i in range(1, len(f) - 1)]
        return np.array(tris, dtype=np.int32)


def make_shape(cfg: Config) -> Shape:
    """Vertex 0 is the pole; ring i (1..rings) sits at polar angle (pi/2) i / rings."""
    points = [[0.0, 0.0, 1.0]]
    for i in range(1, cfg.rings + 1):
        theta = 0.5 * np.pi * i / cfg.rings
        for j in range(cfg.sectors):
            phi = 2.0 * np.pi * j / cfg.sectors
            r = 1.0 + cfg.bump * np.sin(5.0 * phi) * np.sin(3.0 * theta)
            points.append([r * np.sin(theta) * np.cos(phi), r * np.sin(theta) * np.sin(phi), r * np.cos(theta)])
    points_arr = np.round(np.array(points, dtype=np.float64), cfg.grid) + 0.0  # + 0.0 turns -0.0 into 0.0

    def ring(i: int, j: int) -> int:
        return 1 + (i - 1) * cfg.sectors + j % cfg.sectors

    triangles = [[0, ring(1, j), ring(1, j + 1)] for j in range(cfg.sectors)]
    quads = [
        [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
        for i in range(1, cfg.rings)
        for j in range(cfg.sectors)
    ]
    return Shape(points_arr, np.array(triangles, dtype=np.int32), np.array(quads, dtype=np.int32))


def strip_meshio_timestamp(path: Path) -> None:
    """meshio writes 'Created by meshio vX, <now>' into a comment; drop the time."""
    data = path.read_bytes()
    data = re.sub(rb"(Created by meshio v[0-9.]+), [0-9T:.\-]+", rb"\1", data, count=1)
    path.write_bytes(data)


def meshio_mesh(shape: Shape, dtype: type = np.float64) -> meshio.Mesh:
    quality = np.linspace(0.0, 1.0, len(shape.points))  # an extra vertex property for the PLY readers
    return meshio.Mesh(
        shape.points.astype(dtype),
        [("triangle", shape.triangles), ("quad", shape.quads)],
        point_data={"quality": quality.astype(dtype)},
    )


def write_obj(shape: Shape, path: Path) -> None:
    meshio.write(path, meshio.Mesh(shape.points, [("triangle", shape.triangles), ("quad", shape.quads)]))
    strip_meshio_timestamp(path)


def write_ply_ascii(shape: Shape, path: Path) -> None:
    meshio.write(path, meshio_mesh(shape), file_format="ply", binary=False)
    strip_meshio_timestamp(path)


def write_ply_le(shape: Shape, path: Path) -> None:
    assert meshio.__version__ and np.little_endian, "meshio writes the host's byte order"
    meshio.write(path, meshio_mesh(shape, np.float32), file_format="ply", binary=True)
    strip_meshio_timestamp(path)


def write_ply_be(shape: Shape, path: Path) -> None:
    """By hand: mixed scalar types, an extra vertex property and an extra element after the faces."""
    header = "\n".join(
        [
            "ply",
            "format binary_big_endian 1.0",
            "comment specunion make_formats.py: big-endian, mixed types",
            f"element vertex {len(shape.points)}",
            "property float x",
            "property float64 y",
            "property float32 z",
            "property uchar red",
            f"element face {len(shape.triangles) + len(shape.quads)}",
            "property list uint8 uint32 vertex_indices",
            "property short material",
            "element camera 1",
            "property double focal",
            "property list int float name_chars",
            "end_header",
            "",
        ]
    )
    out = bytearray(header.encode("ascii"))
    for k, (x, y, z) in enumerate(shape.points):
        out += struct.pack(">fdfB", x, y, z, k % 256)
    for f in shape.polygons():
        out += struct.pack(f">B{len(f)}Ih", len(f), *f, 7)
    out += struct.pack(">di2f", 35.0, 2, 1.0, 2.0)
    path.write_bytes(bytes(out))


def write_off(shape: Shape, path: Path) -> None:
    """By hand (meshio's OFF writer drops quads), with a comment and per-face colour columns."""
    lines = ["OFF", "# bumpy hemisphere, specunion make_formats.py", f"{len(shape.points)} {len(shape.polygons())} 0"]
    lines += [" ".join(repr(float(c)) for c in p) for p in shape.points]
    lines += [f"{len(f)} {' '.join(map(str, f))} 200 180 40" for f in shape.polygons()]
    path.write_text("\n".join(lines) + "\n")


def trimesh_triangles(shape: Shape, points: np.ndarray | None = None) -> trimesh.Trimesh:
    return trimesh.Trimesh(
        vertices=shape.points if points is None else points, faces=shape.triangulated(), process=False
    )


def write_stl(shape: Shape, ascii_path: Path, binary_path: Path) -> None:
    mesh = trimesh_triangles(shape)
    ascii_path.write_bytes(trimesh.exchange.stl.export_stl_ascii(mesh).encode("ascii"))
    binary = bytearray(trimesh.exchange.stl.export_stl(mesh))
    # A binary STL whose header starts with "solid", which naive readers mistake for ascii.
    binary[:80] = b"solid bumpy hemisphere (binary STL; header starts with solid)".ljust(80, b" ")
    binary_path.write_bytes(bytes(binary))


def trs_matrix(translation: list[float], rotation_z_deg: float, scale: float) -> np.ndarray:
    a = np.radians(rotation_z_deg)
    m = np.eye(4)
    m[:3, :3] = scale * np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    m[:3, 3] = translation
    return m


def to_local(points: np.ndarray, world_from_local: np.ndarray) -> np.ndarray:
    """Positions whose image under the given transform is `points`."""
    homogeneous = np.column_stack([points, np.ones(len(points))])
    return (np.linalg.inv(world_from_local) @ homogeneous.T).T[:, :3]


def write_gltf(shape: Shape, path: Path) -> None:
    """By hand: a parent node with a translation, a child with rotation + scale, a base64 buffer,
    and two primitives sharing one POSITION accessor: the pole as a TRIANGLE_FAN (mode 6) and the
    quads split into TRIANGLES (mode 4)."""
    translation = [0.25, -0.5, 1.0]
    angle, scale = 90.0, 2.0
    world_from_local = trs_matrix(translation, 0.0, 1.0) @ trs_matrix([0.0, 0.0, 0.0], angle, scale)
    local = to_local(shape.points, world_from_local).astype("<f4")

    s = len(shape.triangles)
    ring1 = [int(t[1]) for t in shape.triangles]
    fan = np.array([0] + ring1 + [ring1[0]], dtype="<u2")  # (i + 1, i + 2, 0) = (r_i, r_i+1, pole)
    assert len(fan) == s + 2
    quads = np.array([[q[0], q[1], q[2], q[0], q[2], q[3]] for q in shape.quads], dtype="<u2").ravel()

    blob = local.tobytes() + fan.tobytes()
    pad = (-len(blob)) % 4
    blob += b"\0" * pad
    quad_offset = len(blob)
    blob += quads.tobytes()
    views = [
        {"buffer": 0, "byteOffset": 0, "byteLength": local.nbytes, "target": 34962},
        {"buffer": 0, "byteOffset": local.nbytes, "byteLength": fan.nbytes, "target": 34963},
        {"buffer": 0, "byteOffset": quad_offset, "byteLength": quads.nbytes, "target": 34963},
    ]
    accessors = [
        {
            "bufferView": 0,
            "componentType": 5126,
            "count": len(local),
            "type": "VEC3",
            "min": [float(v) for v in local.min(axis=0)],
            "max": [float(v) for v in local.max(axis=0)],
        },
        {"bufferView": 1, "componentType": 5123, "count": len(fan), "type": "SCALAR"},
        {"bufferView": 2, "componentType": 5123, "count": len(quads), "type": "SCALAR"},
    ]
    half = np.radians(angle) / 2.0
    document = {
        "asset": {"version": "2.0", "generator": "specunion make_formats.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "placement", "translation": translation, "children": [1]},
            {
                "name": "hemisphere",
                "mesh": 0,
                "rotation": [0.0, 0.0, float(np.sin(half)), float(np.cos(half))],
                "scale": [scale, scale, scale],
            },
        ],
        "meshes": [
            {
                "primitives": [
                    {"attributes": {"POSITION": 0}, "indices": 1, "mode": 6},
                    {"attributes": {"POSITION": 0}, "indices": 2, "mode": 4},
                ]
            }
        ],
        "buffers": [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii"),
            }
        ],
        "bufferViews": views,
        "accessors": accessors,
    }
    path.write_text(json.dumps(document, indent=1) + "\n")


def write_glb(shape: Shape, path: Path) -> None:
    """trimesh's exporter, with the mesh under a node whose matrix scales by 0.5 and translates."""
    world_from_local = trs_matrix([1.0, 2.0, -3.0], 0.0, 0.5)
    mesh = trimesh_triangles(shape, to_local(shape.points, world_from_local))
    scene = trimesh.Scene()
    scene.add_geometry(mesh, node_name="hemisphere", geom_name="hemisphere", transform=world_from_local)
    path.write_bytes(scene.export(file_type="glb"))


def main() -> None:
    shape = make_shape(Config())
    write_obj(shape, OUT / "shape.obj")
    write_off(shape, OUT / "shape.off")
    write_ply_ascii(shape, OUT / "shape_ascii.ply")
    write_ply_le(shape, OUT / "shape_le.ply")
    write_ply_be(shape, OUT / "shape_be.ply")
    write_stl(shape, OUT / "shape_ascii.stl", OUT / "shape_binary.stl")
    write_gltf(shape, OUT / "shape.gltf")
    write_glb(shape, OUT / "shape.glb")
    print(f"{len(shape.points)} vertices, {len(shape.triangles)} triangles, {len(shape.quads)} quads")
    for file in sorted(OUT.glob("shape*")):
        size = file.stat().st_size
        print(f"{file.name:18} {size:7} bytes")
        assert size < MAX_BYTES, f"{file.name} is over {MAX_BYTES} bytes"


if __name__ == "__main__":
    main()
