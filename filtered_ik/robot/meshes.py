"""Which mesh files a URDF may make us read: its package roots, by resolved real path.

A URDF is data, and may come from anyone (a download, a shared log's ``meta["urdf"]``). Its
``<mesh filename=...>`` attributes must not reach files elsewhere on the machine: a replay
embeds every mesh it draws, and assimp parses whatever it opens. So each mesh is resolved
*here*, on the XML, before Pinocchio or assimp opens anything, and must lie (after every
symbolic link is followed) inside one of the URDF's **package roots**:

* each folder given explicitly in ``package_dirs`` (``package://NAME/rest`` is
  ``<dir>/NAME/rest``, first existing wins, as in Pinocchio);
* for a ``package://NAME/...`` not found there: the folder ``NAME`` found by walking up from
  the URDF's folder (a ROS package ``NAME/urdf/x.urdf``, or ``.../share/NAME/...``): an
  ancestor named ``NAME``, or an ancestor holding a ROS package ``NAME`` (a folder with a
  ``package.xml``: a sibling package of a workspace). The walk stops at the
  first match, goes up at most :data:`MAX_WALK_UP` levels, never reaches ``/`` and never
  admits a top-level folder (``/tmp``, ``/etc``), the home folder or anything above the
  user's ``package_dirs``;
* the URDF's own folder, for a relative path.

``model://`` and every URL scheme but ``package://`` and ``file://``, NUL characters, and
absolute (or ``file://``) and relative paths that resolve outside the roots are refused
(:class:`~filtered_ik.errors.UnsafeMeshPathError`); an absolute path inside a root (what
xacro writes) is accepted.
Only ``filename`` attributes of real ``<mesh>`` elements count (comments and text do not).
:func:`confined_urdf` returns the URDF with every mesh replaced by its checked absolute
path (and textures dropped), so Pinocchio searches nothing itself.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from ..errors import RobotModelError, UnsafeMeshPathError

#: Levels above the URDF's folder the ``package://NAME`` walk may climb (example-robot-data's
#: ``share/example-robot-data/robots/<arm>/urdf/x.urdf`` needs 3).
MAX_WALK_UP = 4
_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*):")


def _shown(text: str) -> str:
    """``text`` on one line, control characters escaped, at most 200 characters."""
    return text.encode("unicode_escape").decode("ascii")[:200]


def _real(p: str | Path) -> Path:
    return Path(os.path.realpath(p))


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def _home() -> Path | None:
    try:
        return _real(Path.home())
    except (RuntimeError, KeyError, OSError):
        return None


def _walk_for_package(name: str, urdf_folder: Path, ceilings: Sequence[Path]) -> Path | None:
    """The folder ``name`` for ``package://name/...`` found by walking up from ``urdf_folder``
    (see the module doc), or ``None``."""
    if not name or name in (".", "..") or "/" in name or "\\" in name:
        return None
    home = _home()
    folder = urdf_folder
    for _ in range(MAX_WALK_UP + 1):
        if folder.parent == folder:  # reached "/": never a root, never searched
            return None
        for candidate in (folder, folder / name):
            if candidate.name != name or not candidate.is_dir():
                continue
            if candidate != folder and not (candidate / "package.xml").is_file():
                continue  # a sibling counts only if it is a ROS package (not ~/.ssh beside the URDF)
            real = _real(candidate)
            too_broad = real.parent == real or real.parent.parent == real.parent  # "/" or "/tmp"
            too_broad = too_broad or (home is not None and _inside(home, real))  # home or above it
            too_broad = too_broad or any(_inside(c, real) and c != real for c in ceilings)
            return None if too_broad else real
        if any(folder == c for c in ceilings):
            return None  # never above the user's chosen roots
        folder = folder.parent
    return None


class MeshResolver:
    """Resolves and confines the mesh file names of one URDF (see the module doc).

    Args:
        urdf_path: The URDF file.
        package_dirs: Folders given explicitly for ``package://`` URIs.
    """

    def __init__(self, urdf_path: str | Path, package_dirs: Sequence[str | Path] = ()) -> None:
        self.urdf_folder = _real(Path(urdf_path)).parent
        self.package_dirs = [Path(d) for d in package_dirs]
        self.explicit_roots = [_real(d) for d in package_dirs if Path(d).is_dir()]
        self.packages: list[str] = []

    def roots(self, names: Sequence[str] = ()) -> list[Path]:
        """The package roots: the URDF's folder, the explicit package folders, and the walked
        folder of each ``package://NAME`` in ``names``."""
        found = [self.urdf_folder, *self.explicit_roots]
        for name in names:
            walked = _walk_for_package(name, self.urdf_folder, self.explicit_roots)
            if walked is not None and walked not in found:
                found.append(walked)
        return found

    def _refuse(self, filename: str, why: str) -> UnsafeMeshPathError:
        shown = _shown(filename)
        return UnsafeMeshPathError(
            f"mesh file '{shown}' {why}: refusing to embed it (nothing was opened). Meshes must lie "
            f"inside the URDF's folder ('{self.urdf_folder}') or its package folders: give a relative "
            "path or package://NAME/..., or pass the folder in package_dirs"
        )

    def resolve(self, filename: str) -> Path:
        """The checked real path of the mesh ``filename`` (a URDF attribute value), else
        :class:`~filtered_ik.errors.UnsafeMeshPathError` (outside the roots, a refused form)
        or :class:`~filtered_ik.errors.RobotModelError` (inside, but missing)."""
        if not isinstance(filename, str) or not filename.strip():
            raise RobotModelError("a <mesh> element has no filename")
        if "\x00" in filename:
            raise self._refuse(filename, "contains a NUL character")
        scheme = _SCHEME.match(filename)
        if scheme and scheme.group(1).lower() == "file" and filename[5:7] == "//":
            filename = filename[7:]  # file:///abs/path: an absolute path, confined below
            scheme = None
        if scheme and scheme.group(1).lower() != "package":
            raise self._refuse(filename, f"uses the '{scheme.group(1)}:' scheme (only package:// is read)")
        if scheme:
            rest = filename[len(scheme.group(0)) :]
            if not rest.startswith("//"):
                raise self._refuse(filename, "is not of the form package://NAME/path")
            name, _, sub = rest[2:].partition("/")
            candidates = [(d / name / sub, _real(d)) for d in self.package_dirs if d.is_dir()]
            walked = _walk_for_package(name, self.urdf_folder, self.explicit_roots)
            if walked is not None:
                candidates.append((walked / sub, walked))
            if not candidates:
                raise self._refuse(filename, f"names package '{name}', which is not found near the URDF")
            existing = [(c, r) for c, r in candidates if os.path.lexists(c)]
            path, root = existing[0] if existing else candidates[0]
        else:
            path, root = self.urdf_folder / filename, self.urdf_folder  # an absolute path stays one
        real = _real(path)
        if os.path.isabs(filename):  # allowed only inside a root (xacro writes absolute paths)
            root = next((r for r in self.roots(self.packages) if _inside(real, r)), root)
        if not _inside(real, root):
            raise self._refuse(filename, f"resolves to '{real}', outside the URDF's folder and package folders")
        if not real.is_file():
            raise RobotModelError(f"mesh file '{_shown(filename)}' not found (looked for '{_shown(str(path))}')")
        return real


class ConfinedUrdf(NamedTuple):
    """A URDF with its meshes checked (see :func:`confined_urdf`)."""

    text: str
    """The URDF, every ``<mesh filename>`` an absolute checked real path, no ``<texture>``."""
    roots: list[Path]
    """The package roots the meshes were confined to."""
    meshes: list[Path]
    """Each distinct mesh file, checked (for size caps: stat these, resolve nothing again)."""


def confined_urdf(urdf_path: str | Path, package_dirs: Sequence[str | Path] = ()) -> ConfinedUrdf:
    """The URDF with every ``<mesh filename>`` replaced by its checked absolute real path and
    ``<texture>`` elements dropped, its package roots and its mesh files. Raises
    :class:`~filtered_ik.errors.UnsafeMeshPathError` for the first mesh that is refused."""
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotModelError(f"cannot read URDF '{path}': {exc}") from exc
    resolver = MeshResolver(path, package_dirs)
    meshes = list(root.iter("mesh"))
    for mesh in meshes:
        m = re.match(r"package://([^/]*)/", mesh.get("filename", ""), re.IGNORECASE)
        if m and m.group(1) not in resolver.packages:
            resolver.packages.append(m.group(1))
    files: list[Path] = []
    for mesh in meshes:
        real = resolver.resolve(mesh.get("filename", ""))
        mesh.set("filename", str(real))
        if real not in files:
            files.append(real)
    for parent in root.iter():
        for tex in parent.findall("texture"):
            parent.remove(tex)
    return ConfinedUrdf(ET.tostring(root, encoding="unicode"), resolver.roots(resolver.packages), files)
