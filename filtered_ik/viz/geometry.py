"""A robot's URDF geometry as meshcat objects, with mesh files read only from trusted folders.

Every geometry object of the drawn model (URDF visuals or collision shapes) becomes one
meshcat node ``<root>/<group>/<name>`` whose transform is the object's world placement
``oMg`` (Pinocchio ``updateGeometryPlacements``); the shape sits on a child node ``shape``
whose fixed transform holds the mesh scale, so the animated node stays rigid.
Primitives (box, sphere, cylinder, capsule) are drawn as meshcat primitives; meshes (STL,
OBJ, COLLADA) as the triangles Pinocchio loaded from them, but only from inside the URDF's
package roots (:mod:`filtered_ik.robot.meshes`): anything else is refused with
:class:`UnsafeMeshPathError` before any file is opened (a replay would otherwise embed any
file on the machine).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import GeometryError, UnsafeMeshPathError
from ..robot.meshes import confined_urdf
from ..validation import choice

GEOMETRIES = ("auto", "visual", "collision")
#: Bytes of mesh files per robot above which ``geometry="auto"`` draws the collision shapes.
VISUAL_MESH_BUDGET = 2_000_000
_MESH_FORMATS = {".stl": "stl", ".obj": "obj", ".dae": "dae"}


@dataclass
class DrawnGeometry:
    """The geometry of one robot as drawn.

    Attributes:
        model: Pinocchio model (reduced to the robot's controlled joints).
        geom_model: The drawn ``pin.GeometryModel``.
        group: ``"visuals"`` or ``"collisions"``: the node group the objects sit under.
        names: Node name of each geometry object (unique within the group).
        objects: meshcat geometry of each object.
        intrinsic: Per object, a 4×4 transform applied after the placement (mesh scale,
            meshcat's y-axis cylinders turned onto the URDF's z axis).
    """

    model: Any
    geom_model: Any
    group: str
    names: list[str]
    objects: list[Any]
    intrinsic: list[np.ndarray]

    def placements(self, q_pin: np.ndarray, data: Any = None, gdata: Any = None) -> np.ndarray:
        """World placements ``oMg`` (k, 4, 4) of the geometry objects at Pinocchio
        configuration ``q_pin`` (rigid: the intrinsic transform sits on a child node)."""
        import pinocchio as pin

        data = self.model.createData() if data is None else data
        gdata = pin.GeometryData(self.geom_model) if gdata is None else gdata
        pin.updateGeometryPlacements(self.model, data, self.geom_model, gdata, q_pin)
        return np.array([gdata.oMg[i].homogeneous for i in range(len(self.names))])


def check_mesh_path(mesh: str, roots: Sequence[Path]) -> Path:
    """``mesh`` resolved (symlinks followed) if it lies inside one of ``roots``, else
    :class:`UnsafeMeshPathError` naming the file and the folders allowed."""
    real = Path(os.path.realpath(mesh))
    for root in roots:
        if real == root or root in real.parents:
            return real
    allowed = ", ".join(f"'{r}'" for r in roots)
    raise UnsafeMeshPathError(
        f"mesh file '{mesh}' lies outside the URDF's folder and package folders ({allowed}); "
        "refusing to embed it. Put the mesh under one of them or pass its folder in package_dirs"
    )


#: Largest mesh file drawn [bytes] and largest total per robot: a 100 MB mesh took 233 s and
#: 1.6 GB to load and would not fit in a replay anyway (the bundled arms' largest is 2.4 MB).
MAX_MESH_FILE_BYTES = 32 * 2**20
MAX_MESH_TOTAL_BYTES = 64 * 2**20


def urdf_mesh_files(urdf_path: Path, package_dirs: Sequence[str]) -> list[Path]:
    """The mesh files the URDF's ``<mesh filename=...>`` elements name, each confined to the
    URDF's package roots and resolved by real path (:func:`filtered_ik.robot.meshes.confined_urdf`:
    nothing outside the roots is ever named, let alone opened)."""
    return list(confined_urdf(urdf_path, package_dirs).meshes)


def check_mesh_sizes(urdf_path: Path, package_dirs: Sequence[str]) -> None:
    """Refuse (:class:`GeometryError`) a mesh file over :data:`MAX_MESH_FILE_BYTES`, or meshes
    over :data:`MAX_MESH_TOTAL_BYTES` in all, from their sizes on disk, before any is loaded."""
    check_mesh_list_sizes(urdf_path, urdf_mesh_files(urdf_path, package_dirs))


def check_mesh_list_sizes(urdf_path: Path, meshes: Sequence[Path]) -> None:
    """:func:`check_mesh_sizes` on an already confined list of mesh files."""
    total = 0
    for f in meshes:
        size = f.stat().st_size
        if size > MAX_MESH_FILE_BYTES:
            raise GeometryError(
                f"mesh file '{f}' of '{urdf_path.name}' is {size / 1e6:.0f} MB, over the "
                f"{MAX_MESH_FILE_BYTES / 1e6:.0f} MB limit for drawing; decimate it or draw the collision shapes"
            )
        total += size
    if total > MAX_MESH_TOTAL_BYTES:
        raise GeometryError(
            f"the meshes of '{urdf_path.name}' are {total / 1e6:.0f} MB in all, over the "
            f"{MAX_MESH_TOTAL_BYTES / 1e6:.0f} MB limit for drawing; decimate them"
        )


def native_error_text(exc: BaseException) -> str:
    """The useful part of a C++ (Pinocchio, coal/assimp, urdfdom) exception message, on one
    line: the ``message:`` section without ``From file: …/assimp.cpp``, ``in function`` and
    ``at line`` noise (or the first line when there is no such section)."""
    text = str(exc).strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    noise = ("from file:", "in function:", "at line:", "hint:")
    if any(ln.lower().startswith("message:") for ln in lines):
        start = next(i for i, ln in enumerate(lines) if ln.lower().startswith("message:"))
        kept = [lines[start][len("message:") :].strip(), *lines[start + 1 :]]
        kept = [ln for ln in kept if ln and not ln.lower().startswith(noise)]
        return " ".join(kept) or type(exc).__name__
    kept = [ln for ln in lines if not ln.lower().startswith(noise)]
    return kept[0] if kept else type(exc).__name__


def mesh_bytes(geom_model: Any) -> int:
    """Total size [bytes] of the mesh files a geometry model names."""
    total = 0
    for g in geom_model.geometryObjects:
        path = getattr(g, "meshPath", "")
        if path and os.path.isfile(path):
            total += os.path.getsize(path)
    return total


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _meshcat_object(obj: Any, roots: Sequence[Path]) -> tuple[Any, np.ndarray]:
    """(meshcat geometry, intrinsic 4×4) of one Pinocchio geometry object."""
    import coal
    import meshcat.geometry as g

    geom = obj.geometry
    scale = np.diag([*np.asarray(obj.meshScale, float), 1.0])
    if isinstance(geom, coal.Box):
        return g.Box((2.0 * np.asarray(geom.halfSide)).tolist()), np.eye(4)
    if isinstance(geom, coal.Sphere):
        return g.Sphere(float(geom.radius)), np.eye(4)
    if isinstance(geom, coal.Cylinder):  # meshcat's cylinder runs along y, URDF's along z
        return g.Cylinder(2.0 * float(geom.halfLength), float(geom.radius)), _rot_x(np.pi / 2)
    if isinstance(geom, coal.Capsule):  # drawn as its enclosing cylinder
        length = 2.0 * (float(geom.halfLength) + float(geom.radius))
        return g.Cylinder(length, float(geom.radius)), _rot_x(np.pi / 2)
    path = getattr(obj, "meshPath", "")
    fmt = _MESH_FORMATS.get(Path(path).suffix.lower()) if path else None
    if fmt is None:
        raise GeometryError(
            f"geometry '{obj.name}' ({type(geom).__name__}, '{path}') cannot be drawn: "
            "use a box, sphere, cylinder or an .stl/.obj/.dae mesh"
        )
    real = check_mesh_path(path, roots)
    if isinstance(geom, coal.BVHModelBase) and geom.num_tris > 0:
        # the triangles Pinocchio loaded (any format assimp reads, scale applied): compact
        # binary arrays instead of the file's text, and no COLLADA parsing in the page
        vertices = np.asarray(geom.vertices(), dtype=np.float32)
        tris = (geom.tri_indices(k) for k in range(geom.num_tris))
        faces = np.array([(t[0], t[1], t[2]) for t in tris], dtype=np.uint32)
        return g.TriangularMeshGeometry(vertices, faces), np.eye(4)
    loader = {"stl": g.StlMeshGeometry, "obj": g.ObjMeshGeometry, "dae": g.DaeMeshGeometry}[fmt]
    try:
        return loader.from_file(str(real)), scale
    except (OSError, UnicodeDecodeError) as exc:
        raise GeometryError(f"cannot read mesh '{path}' of geometry '{obj.name}': {exc}") from exc


def drawn_geometry(robot: Any, geometry: str = "auto") -> DrawnGeometry:
    """Load ``robot``'s geometry for drawing.

    ``geometry``: ``"visual"`` (URDF visuals), ``"collision"`` (collision shapes), or
    ``"auto"``: the visuals unless their mesh files exceed :data:`VISUAL_MESH_BUDGET` (the
    Panda's are 11 MB of COLLADA), then the collision shapes.
    """
    import pinocchio as pin

    choice(geometry, GEOMETRIES, "geometry")
    # every mesh resolved and confined on the XML first: Pinocchio gets absolute checked paths
    # only (it searches no folder itself), so assimp never opens a file outside the roots
    text, roots, meshes = confined_urdf(robot.urdf_path, robot.package_dirs)
    check_mesh_list_sizes(Path(robot.urdf_path), meshes)  # from their sizes on disk, before any is loaded
    try:
        full = pin.buildModelFromUrdf(str(robot.urdf_path))
        visual = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.VISUAL, package_dirs=[])
        collision = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.COLLISION, package_dirs=[])
    except (ValueError, RuntimeError, OSError) as exc:
        raise GeometryError(
            f"cannot load the geometry of '{robot.urdf_path}': {native_error_text(exc)} "
            "(fix or replace that mesh file, or remove its <visual>/<collision>)"
        ) from exc
    if robot.full_model_lock_ids:
        from ..robot.model import unclash_locked_joints

        unclash_locked_joints(full, robot.full_model_lock_ids)  # as the robot's own reduction did
        model, (visual, collision) = pin.buildReducedModel(
            full, [visual, collision], list(robot.full_model_lock_ids), robot.full_model_reference
        )
    else:
        model = full
    use_collision = geometry == "collision" or (
        geometry == "auto" and collision.ngeoms > 0 and mesh_bytes(visual) > VISUAL_MESH_BUDGET
    )
    geom_model, group = (collision, "collisions") if use_collision else (visual, "visuals")
    names: list[str] = []
    objects: list[Any] = []
    intrinsic: list[np.ndarray] = []
    for obj in geom_model.geometryObjects:
        mc, extra = _meshcat_object(obj, roots)
        name = obj.name
        while name in names:  # meshcat nodes are addressed by name: keep them unique
            name += "_"
        names.append(name)
        objects.append(mc)
        intrinsic.append(extra)
    return DrawnGeometry(model, geom_model, group, names, objects, intrinsic)
