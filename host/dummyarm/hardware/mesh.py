"""Solid -> triangle mesh for printing, checked closed and manifold.

build123d's own STL export can leave open edges (degenerate triangles at poles and seams,
docs/sources.md, Toolchain), so the mesh is built from the solid's tessellation, vertices shared by
position, zero-area triangles dropped, and then checked: a part that does not give a
watertight, consistently wound mesh is an error, never a file.
"""

from __future__ import annotations

import numpy as np
import trimesh
from build123d import Pos, Rot, Shape, Solid

from dummyarm.errors import DummyarmError

DEFAULT_TOLERANCE_MM = 0.05  # chordal deviation: below an FDM nozzle's resolution
ANGULAR_TOLERANCE_RAD = 0.15  # about 42 facets round a full circle at most
VOLUME_RTOL = 0.02  # a closed mesh's volume may differ from the solid's by its chords only


def print_pose(
    solid: Solid, up: tuple[float, float, float], bed_mm: tuple[float, float, float]
) -> tuple[Solid, np.ndarray]:
    """The solid turned so `up` (an assembly direction: +X, -X, +Z or -Z) points up, resting on
    the bed, centred on it; and the 4 x 4 matrix from assembly to bed coordinates (mm)."""
    ux, _, uz = up
    turn = np.eye(4)
    turned = solid
    if ux:  # the arm's long axis upright: turn about Y
        turned = Rot(0, -90 * ux, 0) * turned
        turn[:3, :3] = [[0, 0, -ux], [0, 1, 0], [ux, 0, 0]]
    elif uz < 0:
        turned = Rot(180, 0, 0) * turned
        turn[:3, :3] = np.diag([1.0, -1.0, -1.0])
    bb = turned.bounding_box()
    shift = (bed_mm[0] / 2 - bb.center().X, bed_mm[1] / 2 - bb.center().Y, -bb.min.Z)
    turn[:3, 3] = shift
    return Pos(*shift) * turned, turn


def to_mesh(shape: Shape, name: str, tolerance_mm: float = DEFAULT_TOLERANCE_MM) -> trimesh.Trimesh:
    vertices, triangles = shape.tessellate(tolerance_mm, ANGULAR_TOLERANCE_RAD)
    mesh = trimesh.Trimesh(
        np.array([tuple(v) for v in vertices], dtype=np.float64),
        np.array(triangles, dtype=np.int64),
        process=True,
    )
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        raise DummyarmError(f"{name}: the tessellated part is not a closed manifold; not writing it")
    if mesh.volume < 0:
        mesh.invert()
    if not mesh.is_volume or abs(mesh.volume - shape.volume) > VOLUME_RTOL * shape.volume:
        raise DummyarmError(
            f"{name}: mesh volume {mesh.volume:.0f} mm3 differs from the solid's {shape.volume:.0f}"
        )
    return mesh
