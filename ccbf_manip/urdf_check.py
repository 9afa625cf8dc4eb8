"""Safe URDF/SRDF parsing and validation before Pinocchio sees a file.

Pinocchio's URDF parser reports broken files tersely (or crashes on a missing mesh
deep in the geometry loader). This module parses the XML first with a hardened
``lxml`` parser (no entity expansion, no network, no DTD loading), validates the
robot description with :mod:`yourdfpy`, resolves every mesh filename against the
URDF directory and the package directories, and raises :class:`RobotLoadError`
with a message that names the element, the file and the places searched.

The validated XML, with every mesh filename rewritten to the absolute path it was
resolved to, is what Pinocchio then builds: validation and model cannot disagree.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yourdfpy
from lxml import etree

from .exceptions import RobotLoadError

__all__ = [
    "RobotLoadError",
    "SrdfInfo",
    "UrdfReport",
    "check_urdf",
    "normalize_package_dirs",
    "parse_srdf",
    "parse_xml",
]


@dataclass
class UrdfReport:
    """What the URDF check found.

    Attributes:
        path:
            The URDF file (or ``"<string>"``).
        robot_name:
            The ``<robot name=...>`` attribute.
        links, joints:
            Element counts.
        meshes:
            ``(link, kind, original filename, resolved path)`` for every mesh.
        warnings:
            Non-fatal findings of yourdfpy's validator (e.g. missing inertials).
        xml:
            The validated XML with mesh filenames rewritten to absolute paths.
    """

    path: str
    robot_name: str
    links: int
    joints: int
    meshes: list[tuple[str, str, str, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    xml: str = ""


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        huge_tree=False,
        remove_comments=True,
    )


def parse_xml(source: str | Path, *, what: str = "URDF") -> tuple[etree._Element, str]:
    """Parse an XML file (or string) safely.

    Entity declarations are refused outright: an external entity could pull a local file
    into the model and an entity bomb could exhaust memory.

    Args:
        source:
            A path to the file, or the XML text itself (detected by a leading ``<``).
        what:
            Used in error messages ("URDF", "SRDF").

    Returns:
        (root, label):
            The root element and a label for messages (the path or ``"<string>"``).
    """
    text_given = isinstance(source, str) and source.lstrip().startswith("<")
    label = "<string>" if text_given else str(source)
    if isinstance(source, str) and text_given:
        data = source.encode()
    else:
        path = Path(source)
        if not path.is_file():
            raise RobotLoadError(f"{what} file not found: {path}")
        data = path.read_bytes()
    try:
        tree = etree.fromstring(data, _parser()).getroottree()
    except etree.XMLSyntaxError as exc:
        if "entit" in str(exc).lower():  # e.g. an external entity used in an attribute
            raise RobotLoadError(
                f"{what} {label}: refusing a document that uses XML entities ({exc}); "
                "external entities and entity expansion are not allowed"
            ) from None
        raise RobotLoadError(f"{what} {label}: malformed XML: {exc}") from None
    dtd = tree.docinfo.internalDTD
    if dtd is not None and (list(dtd.iterentities()) or b"<!ENTITY" in data):
        raise RobotLoadError(
            f"{what} {label}: refusing a document with <!ENTITY> declarations "
            "(external entities and entity expansion are not allowed)"
        )
    return tree.getroot(), label


def normalize_package_dirs(package_dirs: str | Path | Iterable[str | Path] | None) -> tuple[Path, ...]:
    """``package_dirs`` as a tuple of paths: one string or Path is *one* directory, ``~`` is expanded.

    (A plain string used to be iterated character by character.)
    """
    if package_dirs is None:
        return ()
    if isinstance(package_dirs, (str, Path)):
        package_dirs = [package_dirs]
    return tuple(Path(p).expanduser() for p in package_dirs)


def _package_relative(filename: str) -> str:
    """The path after ``package://``.

    ``package:///NAME/x`` is ``NAME/x`` (Pinocchio joins the package directory and the rest,
    so the extra slash is harmless there too).
    """
    return filename[len("package://") :].lstrip("/")


def _resolve_mesh(
    filename: str, base_dir: Path | None, package_dirs: Sequence[Path]
) -> tuple[Path | None, list[Path], str | None]:
    """Resolve a mesh filename; return (path or None, searched, refusal reason)."""
    searched: list[Path] = []
    if filename.startswith("package://"):
        rel = _package_relative(filename)
        for root in package_dirs:
            cand = (root / rel).resolve()
            if not _inside(cand, root):
                return None, searched, f"escapes package directory {root}"
            searched.append(cand)
            if cand.is_file():
                return cand, searched, None
        return None, searched, None
    if filename.startswith("file://"):
        cand = Path(filename[len("file://") :])
        searched.append(cand)
        return (cand if cand.is_file() else None), searched, None
    cand_path = Path(filename)
    if cand_path.is_absolute():
        searched.append(cand_path)
        return (cand_path if cand_path.is_file() else None), searched, None
    roots = ([base_dir] if base_dir is not None else []) + list(package_dirs)
    for root in roots:
        cand = (root / cand_path).resolve()
        searched.append(cand)
        if not any(_inside(cand, r) for r in roots):
            continue
        if cand.is_file():
            return cand, searched, None
    if searched and not any(any(_inside(c, r) for r in roots) for c in searched):
        return None, searched, "escapes the URDF directory and every package directory"
    return None, searched, None


def _likely_package_roots(base_dir: Path | None) -> list[Path]:
    """Cheap places to look for a missing package.

    The URDF's parent directories (up to 4 levels) and the example-robot-data share directory.
    """
    roots: list[Path] = []
    if base_dir is not None:
        roots += [base_dir, *list(base_dir.parents)[:4]]
    try:
        from .registry import erd_share_dir

        roots.append(erd_share_dir())
    except FileNotFoundError:
        pass
    return roots


def _missing_package_message(
    package: str, refs: list[tuple[str, str, list[Path]]], pkgs: Sequence[Path], base_dir: Path | None
) -> str:
    """One short line for every mesh of a package that resolved nowhere.

    ``refs`` holds (link, filename, paths searched) of each such mesh.
    """
    link, fname, searched = refs[0]
    tried = ", ".join(str(p) for p in pkgs) or "none (no package_dirs given)"
    where = ", ".join(str(p) for p in searched)
    rel = _package_relative(fname)
    hint = next((r for r in _likely_package_roots(base_dir) if (r / rel).is_file()), None)
    fix = f"; pass package_dirs=['{hint}'] (it has {package}/)" if hint else ""
    return (
        f"package '{package}' not found for {len(refs)} mesh(es), e.g. link '{link} mesh '{fname}'"
        + (f" (searched {where})" if where else "")
        + f"; package_dirs tried: {tried}{fix}"
    )


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def _yourdfpy_findings(root: etree._Element) -> tuple[list[str], list[str]]:
    """Run yourdfpy's parser and validator, element by element, for context."""
    errors: list[str] = []
    warnings: list[str] = []
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)
    except Exception as exc:  # yourdfpy raises bare exceptions on bad attributes
        return [f"yourdfpy could not parse the robot: {exc}"], warnings
    checker = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    for kind, items, fn in (
        ("link", robot.links, checker._validate_link),
        ("joint", robot.joints, checker._validate_joint),
    ):
        for item in items:
            checker._errors = []
            fn(item)
            for err in checker._errors:
                msg = f"{kind} '{item.name}': {err}"
                fatal = isinstance(err, yourdfpy.URDFIncompleteError) or type(err) is yourdfpy.URDFError
                (errors if fatal else warnings).append(msg)
    return errors, warnings


def _structure_errors(root: etree._Element) -> list[str]:
    errors: list[str] = []
    links = [el.get("name") for el in root.findall("link")]
    link_set = set(links)
    for dup in sorted({n for n in links if links.count(n) > 1}):
        errors.append(f"link '{dup}' is defined more than once")
    children: set[str] = set()
    for joint in root.findall("joint"):
        name = joint.get("name")
        kind = joint.get("type")
        if kind not in URDF_JOINT_TYPES:
            hint = (
                ": spherical joints are not supported (URDF has none); model a ball joint as three revolute "
                "joints about x, y and z through links without geometry"
                if kind == "spherical"
                else f"; URDF joint types are {', '.join(URDF_JOINT_TYPES)}"
            )
            errors.append(f"joint '{name}': type '{kind}' is not a URDF joint type{hint}")
        for tag in ("parent", "child"):
            el = joint.find(tag)
            link = None if el is None else el.get("link")
            if link is None:
                errors.append(f"joint '{name}': missing <{tag} link=...>")
            elif link not in link_set:
                errors.append(f"joint '{name}': {tag} link '{link}' is not defined")
            elif tag == "child":
                children.add(link)
        limit = joint.find("limit")
        if limit is not None and joint.get("type") in ("revolute", "prismatic"):
            try:
                lo, hi = float(limit.get("lower", 0)), float(limit.get("upper", 0))
            except ValueError:
                errors.append(f"joint '{name}': <limit> lower/upper are not numbers")
                continue
            if lo > hi:
                errors.append(f"joint '{name}': <limit> lower {lo} > upper {hi}")
    roots = link_set - children
    if link_set and len(roots) != 1:
        errors.append(f"the URDF must have exactly one root link, found {sorted(roots)}")
    return errors


#: The joint types of the URDF specification (what urdfdom and Pinocchio read).
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def check_urdf(
    source: str | Path,
    *,
    package_dirs: str | Path | Iterable[str | Path] = (),
    require_meshes: bool = True,
) -> UrdfReport:
    """Parse and validate a URDF; resolve its meshes.

    Args:
        source:
            Path to a ``.urdf`` file or the XML text.
        package_dirs:
            Directories in which ``package://NAME/...`` (or ``package:///NAME/...``, as
            Pinocchio accepts it) resolves to ``DIR/NAME/...``; one string or Path is one
            directory; ``~`` is expanded. A resolved path must stay inside its directory.
        require_meshes:
            Raise when a referenced mesh cannot be found (the default).

    Raises:
        RobotLoadError:
            Malformed XML, a missing element or attribute, an undefined link, a mesh that
            cannot be found (naming the link, the filename and every path searched; a missing
            package in one line naming the package, the directories tried and, when one of
            the URDF's parent directories or example-robot-data has it, the directory to
            pass), or a mesh path that escapes the allowed directories.
    """
    root, label = parse_xml(source, what="URDF")
    if root.tag != "robot":
        raise RobotLoadError(f"URDF {label}: root element is <{root.tag}>, expected <robot>")
    base_dir = None if label == "<string>" else Path(label).resolve().parent
    pkgs = [p.resolve() for p in normalize_package_dirs(package_dirs)]
    errors = _structure_errors(root)
    missing_packages: dict[str, list[tuple[str, str, list[Path]]]] = {}
    yerr, warnings = _yourdfpy_findings(root)
    odd = {f"joint '{j.get('name')}'" for j in root.findall("joint") if j.get("type") not in URDF_JOINT_TYPES}
    errors += [e for e in yerr if not any(e.startswith(o) for o in odd)]  # ours names the type
    out = copy.deepcopy(root)
    report = UrdfReport(label, root.get("name", ""), len(root.findall("link")), len(root.findall("joint")))
    for link in out.findall("link"):
        for kind in ("visual", "collision"):
            for mesh in link.findall(f"{kind}/geometry/mesh"):
                fname = mesh.get("filename")
                if not fname:
                    errors.append(f"link '{link.get('name')}' {kind}: <mesh> has no filename")
                    continue
                path, searched, refusal = _resolve_mesh(fname, base_dir, pkgs)
                where = f"link '{link.get('name')}' {kind} mesh '{fname}'"
                if refusal:
                    errors.append(f"{where}: refused, the path {refusal}")
                elif path is None and require_meshes and fname.startswith("package://"):
                    key = _package_relative(fname).split("/")[0]
                    missing_packages.setdefault(key, []).append((f"{link.get('name')}' {kind}", fname, searched))
                elif path is None and require_meshes:
                    tried = ", ".join(str(s) for s in searched) or "nowhere (no package_dirs given)"
                    errors.append(f"{where} not found; searched: {tried}")
                elif path is not None:
                    mesh.set("filename", str(path))
                    report.meshes.append((link.get("name"), kind, fname, str(path)))
    errors += [_missing_package_message(k, v, pkgs, base_dir) for k, v in missing_packages.items()]
    if errors:
        raise RobotLoadError(f"URDF {label} is invalid:\n  - " + "\n  - ".join(_capped(errors)))
    report.warnings = warnings
    report.xml = etree.tostring(out, encoding="unicode")
    return report


def _capped(errors: list[str], limit: int = 10) -> list[str]:
    """At most ``limit`` error lines (a broken URDF should not print hundreds)."""
    if len(errors) <= limit:
        return errors
    return [*errors[:limit], f"... and {len(errors) - limit} more"]


@dataclass
class SrdfInfo:
    """Disabled collision pairs and named postures read from an SRDF."""

    disabled_pairs: set[frozenset[str]] = field(default_factory=set)
    postures: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    unknown_links: list[str] = field(default_factory=list)


def parse_srdf(path: str | Path, *, link_names: Iterable[str], strict: bool = True) -> SrdfInfo:
    """Read ``<disable_collisions>`` and ``<group_state>`` entries of an SRDF.

    Args:
        path:
            The SRDF file.
        link_names:
            The robot's links, to check every link the SRDF names.
        strict:
            Raise :class:`RobotLoadError` on a link the robot does not have; otherwise skip
            that pair and list it in ``unknown_links`` (an SRDF written for a bigger robot,
            e.g. the full TALOS for its left arm).
    """
    root, label = parse_xml(path, what="SRDF")
    known = set(link_names)
    info = SrdfInfo()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        bad = [x for x in (a, b) if x not in known]
        if bad:
            if strict:
                raise RobotLoadError(
                    f"SRDF {label}: <disable_collisions link1='{a}' link2='{b}'> names unknown "
                    f"link(s) {bad}; the robot's links are {sorted(known)}"
                )
            info.unknown_links += [x for x in bad if x not in info.unknown_links]
            continue
        info.disabled_pairs.add(frozenset((a, b)))
    for gs in root.iter("group_state"):
        joints: dict[str, list[float]] = {}
        for j in gs.findall("joint"):
            try:
                joints[j.get("name")] = [float(v) for v in j.get("value", "").split()]
            except ValueError:
                raise RobotLoadError(
                    f"SRDF {label}: group_state '{gs.get('name')}' joint '{j.get('name')}' "
                    f"has a non-numeric value {j.get('value')!r}"
                ) from None
        info.postures[gs.get("name")] = joints
    return info
