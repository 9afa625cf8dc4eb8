"""Hardening: untrusted robot files and the meshcat server.

* XML entities (external entities pointing at a local file, parameter entities, entity
  bombs) are refused in URDFs and SRDFs; an external DTD or an XInclude is never loaded,
  so nothing from outside the file lands in the model.
* ``package://`` and relative mesh paths escaping the allowed directories are refused.
* The meshcat server started by :mod:`ccbf_manip.viewer` listens on 127.0.0.1 only.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

import ccbf_manip as cm
from ccbf_manip.robot import RobotLoadError
from ccbf_manip.urdf_check import check_urdf, parse_srdf, parse_xml

SECRET = "TOP-SECRET-4f1c"

BODY = """<robot name="{name}">
  <link name="base"/>
  <link name="l1"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>{extra}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


@pytest.fixture()
def secret(tmp_path) -> Path:
    p = tmp_path / "secret.txt"
    p.write_text(SECRET)
    return p


def _doc(doctype: str, *, name: str = "r", extra: str = "") -> str:
    return '<?xml version="1.0"?>\n' + doctype + "\n" + BODY.format(name=name, extra=extra)


def _cases(secret: Path) -> dict[str, str]:
    uri = secret.as_uri()
    lol = "".join(f'<!ENTITY lol{i} "{"&lol%d;" % (i - 1) * 10}">' for i in range(1, 10))  # noqa: UP031
    return {
        "external entity in attribute": _doc(f'<!DOCTYPE robot [<!ENTITY xxe SYSTEM "{uri}">]>', name="&xxe;"),
        "external entity in text": _doc(f'<!DOCTYPE robot [<!ENTITY xxe SYSTEM "{uri}">]>', extra="<note>&xxe;</note>"),
        "parameter entity": _doc(f'<!DOCTYPE robot [<!ENTITY % p SYSTEM "{uri}"> %p;]>'),
        "internal entity": _doc('<!DOCTYPE robot [<!ENTITY n "base2">]>', extra="<note>&n;</note>"),
        "billion laughs": _doc(f'<!DOCTYPE robot [<!ENTITY lol0 "lol">{lol}]>', name="&lol9;"),
        "quadratic blowup": _doc(
            f'<!DOCTYPE robot [<!ENTITY a "{"x" * 50000}">]>', extra="<note>" + "&a;" * 2000 + "</note>"
        ),
    }


CASE_NAMES = [
    "external entity in attribute",
    "external entity in text",
    "parameter entity",
    "internal entity",
    "billion laughs",
    "quadratic blowup",
]


@pytest.mark.parametrize("case", CASE_NAMES)
def test_urdf_with_entities_is_refused(tmp_path, secret, case):
    path = tmp_path / "evil.urdf"
    path.write_text(_cases(secret)[case])
    t0 = time.perf_counter()
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(path)
    assert time.perf_counter() - t0 < 2.0  # no expansion happened
    msg = str(e.value)
    assert str(path) in msg and "entit" in msg.lower() and "not allowed" in msg
    assert SECRET not in msg


@pytest.mark.parametrize("case", CASE_NAMES)
def test_urdf_string_with_entities_is_refused(secret, case):
    with pytest.raises(RobotLoadError, match="not allowed"):
        check_urdf(_cases(secret)[case])


def test_utf16_encoded_entity_is_refused(tmp_path, secret):
    # The raw-bytes b"<!ENTITY" test cannot see UTF-16; the parsed DTD check must.
    text = _cases(secret)["external entity in text"].replace(
        '<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>'
    )
    path = tmp_path / "evil16.urdf"
    path.write_bytes(text.encode("utf-16"))
    with pytest.raises(RobotLoadError, match="not allowed"):
        cm.load_robot(path)


@pytest.mark.parametrize("case", CASE_NAMES)
def test_srdf_with_entities_is_refused(tmp_path, secret, case):
    # Same documents, with the URDF body replaced by an SRDF body for planar_4dof.
    xml = _cases(secret)[case]
    head, body = xml[: xml.index("<robot")], xml[xml.index("<robot") :]
    name = body.split('name="', 1)[1].split('"', 1)[0]
    note = body[body.index("<note>") : body.index("</note>") + 7] if "<note>" in body else ""
    srdf = tmp_path / "evil.srdf"
    srdf.write_text(f'{head}<robot name="{name}"><disable_collisions link1="link1" link2="link3"/>{note}</robot>')
    with pytest.raises(RobotLoadError) as e:
        parse_srdf(srdf, link_names=["link1", "link3"])
    assert str(e.value).startswith(f"SRDF {srdf}") and "not allowed" in str(e.value)
    with pytest.raises(RobotLoadError, match="not allowed"):
        cm.load_robot("planar_4dof", srdf=srdf)


def test_external_dtd_is_not_loaded(tmp_path, secret):
    # A DOCTYPE with a SYSTEM id but no entity declarations: accepted, never fetched.
    dtd = tmp_path / "evil.dtd"
    dtd.write_text(f'<!ENTITY xxe SYSTEM "{secret.as_uri()}">')
    path = tmp_path / "r.urdf"
    path.write_text(_doc(f'<!DOCTYPE robot SYSTEM "{dtd.as_uri()}">'))
    report = check_urdf(path)
    assert SECRET not in report.xml and "xxe" not in report.xml
    robot = cm.load_robot(path)
    assert robot.nv == 1


def test_xinclude_is_not_processed(tmp_path, secret):
    path = tmp_path / "r.urdf"
    inc = f'<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{secret}" parse="text"/>'
    path.write_text(_doc("", extra=inc))
    report = check_urdf(path)
    assert SECRET not in report.xml
    robot = cm.load_robot(path)
    assert SECRET not in " ".join(f.name for f in robot.model.frames)


def test_undeclared_entity_reference_is_malformed():
    with pytest.raises(RobotLoadError, match="entit"):
        parse_xml('<robot name="&nope;"/>')


# ------------------------------------------------------------------ mesh path escapes
MESH_LINK = """<?xml version="1.0"?>
<robot name="m"><link name="base"/>
  <link name="l1"><{kind}><geometry><mesh filename="{fname}"/></geometry></{kind}></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>
"""


@pytest.fixture()
def layout(tmp_path):
    """tmp/pkgs/arm/meshes/ok.stl (allowed), tmp/outside.stl (not), tmp/pkgs/robot/r.urdf."""
    import trimesh

    pkgs = tmp_path / "pkgs"
    (pkgs / "arm" / "meshes").mkdir(parents=True)
    (pkgs / "robot").mkdir()
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.export(pkgs / "arm" / "meshes" / "ok.stl")
    box.export(tmp_path / "outside.stl")
    return tmp_path, pkgs


def _urdf(where: Path, fname: str, kind: str = "collision") -> Path:
    p = where / "r.urdf"
    p.write_text(MESH_LINK.format(fname=fname, kind=kind))
    return p


def test_package_mesh_inside_is_accepted(layout):
    tmp, pkgs = layout
    robot = cm.load_robot(_urdf(pkgs / "robot", "package://arm/meshes/ok.stl"), package_dirs=[pkgs])
    assert len(robot.collision_model.geometryObjects) == 1


@pytest.mark.parametrize("kind", ["collision", "visual"])
@pytest.mark.parametrize(
    "fname",
    ["package://arm/../../outside.stl", "package://../outside.stl", "package://arm/meshes/../../../outside.stl"],
)
def test_package_mesh_escape_is_refused(layout, fname, kind):
    tmp, pkgs = layout
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(_urdf(pkgs / "robot", fname, kind), package_dirs=[pkgs])
    msg = str(e.value)
    assert f"link 'l1' {kind} mesh '{fname}'" in msg and "refused" in msg and "escapes package directory" in msg
    assert str(pkgs) in msg


@pytest.mark.parametrize(
    "fname", ["../../outside.stl", "../../../../../../etc/hostname", "meshes/../../../outside.stl"]
)
def test_relative_mesh_escape_is_refused(layout, fname):
    tmp, pkgs = layout
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(_urdf(pkgs / "robot", fname), package_dirs=[pkgs])
    msg = str(e.value)
    assert (
        f"mesh '{fname}'" in msg
        and "refused" in msg
        and "escapes the URDF directory and every package directory" in msg
    )


def test_relative_mesh_into_package_dir_is_accepted(layout):
    tmp, pkgs = layout  # ../arm/meshes/ok.stl from pkgs/robot stays inside the package dir pkgs
    robot = cm.load_robot(_urdf(pkgs / "robot", "../arm/meshes/ok.stl"), package_dirs=[pkgs])
    assert len(robot.collision_model.geometryObjects) == 1


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symlinks")
def test_symlink_escaping_package_dir_is_refused(layout):
    tmp, pkgs = layout
    (pkgs / "arm" / "meshes" / "link.stl").symlink_to(tmp / "outside.stl")
    with pytest.raises(RobotLoadError, match="escapes package directory"):
        cm.load_robot(_urdf(pkgs / "robot", "package://arm/meshes/link.stl"), package_dirs=[pkgs])


# ------------------------------------------------------------------ meshcat: localhost only
def _listening_addresses(pid: int) -> list[tuple[str, int]]:
    import psutil

    proc = psutil.Process(pid)
    procs = [proc] + proc.children(recursive=True)
    out = []
    for p in procs:
        for c in p.net_connections(kind="inet"):
            if c.status == psutil.CONN_LISTEN:
                out.append((c.laddr.ip, c.laddr.port))
    return out


def test_meshcat_server_listens_on_localhost_only():
    pytest.importorskip("psutil")
    viewer = pytest.importorskip("ccbf_manip.viewer")
    server = viewer.start_server(timeout=30.0)
    try:
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        assert server.web_url.startswith("http://127.0.0.1:")
        deadline = time.time() + 10
        addrs = _listening_addresses(server.process.pid)
        while len(addrs) < 2 and time.time() < deadline:  # ZMQ and HTTP sockets
            time.sleep(0.1)
            addrs = _listening_addresses(server.process.pid)
        assert len(addrs) >= 2, addrs
        assert all(ip == "127.0.0.1" for ip, _ in addrs), f"meshcat listens on {addrs}"
        ports = {port for _, port in addrs}
        assert int(server.zmq_url.rsplit(":", 1)[1]) in ports
        assert int(server.web_url.split(":")[2].split("/")[0]) in ports
    finally:
        server.stop()
    assert not server.alive


def test_viewer_default_server_is_localhost_only():
    pytest.importorskip("psutil")
    viewer_mod = pytest.importorskip("ccbf_manip.viewer")
    robot = cm.load_robot("point_2d")
    viewer = viewer_mod.Viewer(robot, cm.Scene([cm.Sphere("ball", 0.3, pose=[1.0, 0.0, 0.0])]), quiet=True)
    try:
        assert viewer.server is not None
        addrs = _listening_addresses(viewer.server.process.pid)
        deadline = time.time() + 10
        while len(addrs) < 2 and time.time() < deadline:
            time.sleep(0.1)
            addrs = _listening_addresses(viewer.server.process.pid)
        assert len(addrs) >= 2 and all(ip == "127.0.0.1" for ip, _ in addrs), addrs
    finally:
        viewer.close()
    assert not viewer.server.alive
