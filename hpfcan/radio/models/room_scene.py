"""The scenario's room as a 3-D scene for a ray tracer: triangle meshes, PLY files, Mitsuba XML.

The plan is extruded along z (metres above the floor):

- the room: floor (z = 0), ceiling (z = ``workspace.height_m``) and four walls on the room's
  border, all of ``workspace.material``, each a slab of :data:`ROOM_SLAB_M`;
- every obstacle: its outline (a rectangle, a circle as a regular :data:`CIRCLE_SIDES`-gon
  through its boundary points, or the polygon) extruded from the floor to its ``height_m``
  (None: to the ceiling), sides and top cap of its ``material``. The tracer treats every face
  as a thin slab of :data:`OBSTACLE_FACE_SLAB_M`, so a ray through an obstacle crosses two
  such slabs (in and out), whatever the obstacle's width.

Faces are wound counter-clockwise seen from outside the solid (outward normals; the room's
faces point into the room). :func:`write_scene` writes one binary PLY per surface and the
Mitsuba 3 scene XML that Sionna RT's ``load_scene`` reads, with one ITU radio material
(``itu-radio-material``) per distinct (material, slab) pair.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from hpfcan.scenario.config import (
    CircleObstacle,
    PolygonObstacle,
    RectangleObstacle,
    WorkspaceConfig,
)

__all__ = [
    "CIRCLE_SIDES",
    "OBSTACLE_FACE_SLAB_M",
    "ROOM_SLAB_M",
    "Surface",
    "room_surfaces",
    "write_ply",
    "write_scene",
]

#: Sides of the regular polygon standing in for a circular obstacle (chord error 0.5 % of r).
CIRCLE_SIDES = 32
#: Slab thickness [m] of the room's walls, floor and ceiling for the tracer's slab model.
ROOM_SLAB_M = 0.2
#: Slab thickness [m] of each face of an obstacle.
OBSTACLE_FACE_SLAB_M = 0.1


@dataclass(frozen=True)
class Surface:
    """A triangle mesh: `vertices` (V, 3) [m], `faces` (F, 3) vertex indices, its material."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    material: str
    slab_m: float

    def normals(self) -> np.ndarray:
        """Unit face normals (F, 3), ``(b - a) x (c - a)`` normalised."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def area_m2(self) -> float:
        """Total area of the faces [m^2]."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def outline(shape: RectangleObstacle | CircleObstacle | PolygonObstacle) -> np.ndarray:
    """The shape's outline (k, 2) [m], counter-clockwise."""
    if isinstance(shape, RectangleObstacle):
        (x0, y0), (x1, y1) = shape.min_m, shape.max_m
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    if isinstance(shape, CircleObstacle):
        angle = 2 * np.pi * np.arange(CIRCLE_SIDES) / CIRCLE_SIDES
        return np.asarray(shape.center_m) + shape.radius_m * np.column_stack(
            [np.cos(angle), np.sin(angle)]
        )
    vertices = np.asarray(shape.vertices_m, dtype=float)
    return vertices if _signed_area(vertices) > 0 else vertices[::-1]


def _signed_area(ring: np.ndarray) -> float:
    """Shoelace area (positive when counter-clockwise) [m^2]."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def triangulate(ring: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation (k - 2, 3) of a simple counter-clockwise polygon (k, 2)."""
    remaining = list(range(len(ring)))
    triangles = []
    while len(remaining) > 3:
        for position, index in enumerate(remaining):
            prev = remaining[position - 1]
            nxt = remaining[(position + 1) % len(remaining)]
            a, b, c = ring[prev], ring[index], ring[nxt]
            if _cross(a, b, c) <= 0:  # reflex or degenerate corner: no ear
                continue
            others = [ring[j] for j in remaining if j not in (prev, index, nxt)]
            if any(_in_triangle(p, a, b, c) for p in others):
                continue
            triangles.append((prev, index, nxt))
            del remaining[position]
            break
        else:  # cannot happen for a simple polygon; refuse rather than emit a wrong cap
            raise ValueError("the polygon is not simple: no ear left to clip")
    triangles.append(tuple(remaining))
    return np.asarray(triangles, dtype=np.int64)


def _cross(a, b, c) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _in_triangle(p, a, b, c) -> bool:
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0


def prism(name: str, ring: np.ndarray, height_m: float, material: str) -> Surface:
    """The counter-clockwise `ring` (k, 2) extruded from z = 0 to `height_m`: sides, top and
    bottom caps, outward normals."""
    k = len(ring)
    bottom = np.column_stack([ring, np.zeros(k)])
    top = np.column_stack([ring, np.full(k, height_m)])
    vertices = np.vstack([bottom, top])
    i = np.arange(k)
    j = (i + 1) % k
    sides = np.concatenate([np.column_stack([i, j, k + j]), np.column_stack([i, k + j, k + i])])
    cap = triangulate(ring)
    faces = np.vstack([sides, cap + k, cap[:, ::-1]])
    return Surface(name, vertices, faces, material, OBSTACLE_FACE_SLAB_M)


def room_surfaces(workspace: WorkspaceConfig) -> list[Surface]:
    """The room's six faces (one surface, normals into the room) and one prism per obstacle."""
    width, depth = workspace.size_m
    height = workspace.height_m
    footprint = ((0, 0), (width, 0), (width, depth), (0, depth))
    corners = np.array([[x, y, z] for z in (0.0, height) for (x, y) in footprint], dtype=float)
    # counter-clockwise seen from inside: normals into the room
    quads = [
        (0, 1, 2, 3),  # floor
        (4, 7, 6, 5),  # ceiling
        (0, 4, 5, 1),  # y = 0
        (1, 5, 6, 2),  # x = width
        (2, 6, 7, 3),  # y = depth
        (3, 7, 4, 0),  # x = 0
    ]
    faces = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    surfaces = [Surface("room", corners, faces, workspace.material, ROOM_SLAB_M)]
    for index, shape in enumerate(workspace.obstacles):
        height_m = height if shape.height_m is None else shape.height_m
        surfaces.append(prism(f"obstacle-{index}", outline(shape), height_m, shape.material))
    return surfaces


def write_ply(path: Path, surface: Surface) -> None:
    """Binary little-endian PLY: float32 vertices, uchar-counted int32 triangle indices."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(surface.vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        f"element face {len(surface.faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    face_records = np.zeros(len(surface.faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    face_records["n"] = 3
    face_records["v"] = surface.faces
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(surface.vertices.astype("<f4").tobytes())
        out.write(face_records.tobytes())


def write_scene(workspace: WorkspaceConfig, directory: Path) -> Path:
    """Write every surface as ``meshes/<name>.ply`` and the scene XML; return the XML's path."""
    meshes = directory / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    materials: dict[tuple[str, float], str] = {}
    shapes = []
    for surface in room_surfaces(workspace):
        write_ply(meshes / f"{surface.name}.ply", surface)
        key = (surface.material, surface.slab_m)
        material_id = materials.setdefault(key, f"mat-{surface.material}-{len(materials)}")
        shapes.append(
            f'  <shape type="ply" id={quoteattr(surface.name)}>\n'
            f'    <string name="filename" value="meshes/{surface.name}.ply"/>\n'
            '    <boolean name="face_normals" value="true"/>\n'
            f'    <ref id="{material_id}" name="bsdf"/>\n'
            "  </shape>"
        )
    bsdfs = [
        f'  <bsdf type="itu-radio-material" id="{material_id}">\n'
        f'    <string name="type" value="{material}"/>\n'
        f'    <float name="thickness" value="{slab_m:.6g}"/>\n'
        "  </bsdf>"
        for (material, slab_m), material_id in materials.items()
    ]
    xml = '<scene version="2.1.0">\n' + "\n".join(bsdfs + shapes) + "\n</scene>\n"
    path = directory / "scene.xml"
    path.write_text(xml, encoding="utf-8")
    return path
