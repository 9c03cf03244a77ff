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

from ..errors import RobotModelError, UnsafeMeshPathError
from ..robot.meshes import confined_urdf
from ..validation import choice

GEOMETRIES = ("auto", "visual", "collision")
#: Bytes of mesh files per robot above which ``geometry="auto"`` draws the collision shapes.
VISUAL_MESH_BUDGET = 2_000_000
_MESH_FORMATS = {".stl": "stl", ".obj": "obj", ".dae": "dae"}


class GeometryError(RobotModelError):
    """The robot's geometry cannot be loaded or drawn."""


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
    text, roots, _meshes = confined_urdf(robot.urdf_path, robot.package_dirs)  # _meshes: for size caps
    try:
        full = pin.buildModelFromUrdf(str(robot.urdf_path))
        visual = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.VISUAL, package_dirs=[])
        collision = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.COLLISION, package_dirs=[])
    except (ValueError, RuntimeError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise GeometryError(f"cannot load the geometry of '{robot.urdf_path}': {first}") from exc
    if robot.full_model_lock_ids:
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
