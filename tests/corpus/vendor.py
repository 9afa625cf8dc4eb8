"""Build one vendored corpus robot from a source tree (how ``tests/data/corpus/<name>/`` was made).

Not run by the tests: it records how each vendored robot was derived from its public source so
that the step can be repeated or audited.

For one URDF (already expanded when the source ships xacro):

* ``<visual>``, ``<gazebo>``, ``<transmission>`` and ``<ros2_control>`` elements are dropped
  (the corpus measures collision behaviour; visual meshes are the bulk of every description);
* every collision mesh is resolved (``package://PKG/...`` through the source tree's
  ``package.xml`` files, ``file://`` or relative), loaded with trimesh and written as a binary STL
  under ``<name>/meshes/``; a mesh with more than ``--max-faces`` triangles is decimated
  (quadric decimation) to that count, and the manifest entry says so;
* mesh URIs become ``package://<name>/meshes/<file>.stl``, so the package directory is
  ``tests/data/corpus``;
* the source's licence file is copied to ``<name>/LICENSE`` (or, when the repository has none,
  a note naming the licence its ``package.xml`` declares).

Usage::

    python tests/corpus/vendor.py NAME URDF --src TREE --license FILE_OR_TEXT [--max-faces 4000]

Prints a JSON fragment (``decimated`` meshes, sizes) for the manifest.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path

import trimesh
from lxml import etree

CORPUS = Path(__file__).resolve().parents[1] / "data" / "corpus"
DROP = ("visual", "gazebo", "transmission", "ros2_control")


def package_map(src: Path) -> dict[str, Path]:
    """ROS package name → directory, from every ``package.xml`` under ``src``."""
    out: dict[str, Path] = {}
    for p in src.rglob("package.xml"):
        m = re.search(r"<name>\s*([^<\s]+)\s*</name>", p.read_text(errors="ignore"))
        if m:
            out.setdefault(m.group(1), p.parent.resolve())
    return out


def resolve(uri: str, urdf: Path, packages: dict[str, Path]) -> Path:
    m = re.match(r"package://([^/]+)/(.*)", uri)
    if m:
        return packages[m.group(1)] / m.group(2)
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    return urdf.parent / uri


def vendor(name: str, urdf: Path, src: Path, license_source: str, max_faces: int) -> dict:
    packages = package_map(src)
    out_dir = CORPUS / name
    if out_dir.exists():
        shutil.rmtree(out_dir)
    (out_dir / "meshes").mkdir(parents=True)
    tree = etree.parse(str(urdf), etree.XMLParser(remove_comments=True, remove_blank_text=True))
    root = tree.getroot()
    for tag in DROP:
        for el in root.iter(tag):
            el.getparent().remove(el)
    written: dict[str, str] = {}
    decimated: dict[str, list[int]] = {}
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if uri in written:
            mesh.set("filename", written[uri])
            continue
        path = resolve(uri, urdf, packages)
        tm: trimesh.Trimesh = trimesh.load(str(path), force="mesh")  # type: ignore[assignment]
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", path.stem)
        target = f"{stem}.stl"
        k = 1
        while (out_dir / "meshes" / target).exists():
            k += 1
            target = f"{stem}_{k}.stl"
        faces = len(tm.faces)
        if faces > max_faces:
            tm = tm.simplify_quadric_decimation(face_count=max_faces)
            decimated[target] = [faces, len(tm.faces)]
        tm.export(str(out_dir / "meshes" / target), file_type="stl")
        new_uri = f"package://{name}/meshes/{target}"
        written[uri] = new_uri
        mesh.set("filename", new_uri)
    (out_dir / f"{name}.urdf").write_bytes(
        etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="utf-8")
    )
    lic = Path(license_source)
    if lic.is_file():
        shutil.copyfile(lic, out_dir / "LICENSE")
    else:
        (out_dir / "LICENSE").write_text(license_source.rstrip() + "\n")
    size = sum(p.stat().st_size for p in out_dir.rglob("*") if p.is_file())
    return {"decimated": decimated, "bytes": size, "meshes": len(written)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name")
    ap.add_argument("urdf", type=Path)
    ap.add_argument("--src", type=Path, required=True, help="source tree (for package:// lookups)")
    ap.add_argument("--license", required=True, help="licence file to copy, or the text of a licence note")
    ap.add_argument("--max-faces", type=int, default=4000)
    args = ap.parse_args(argv)
    info = vendor(args.name, args.urdf.resolve(), args.src.resolve(), args.license, args.max_faces)
    json.dump(info, sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
