"""The corpus of bad URDFs: each refused clearly, fast, without a crash, via API and CLI.

The deep-chain and large-DOF files are generated here (they are large and regular).
"""

import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rnc.cli import main
from rnc.exceptions import InvalidUrdfError, UrdfTooLargeError, UrdfValidationError
from rnc.urdf.catalog import TABLE1_URDF
from rnc.urdf.gate import UrdfLimits, check_urdf
from rnc.urdf.robot import Robot

CORPUS = Path(__file__).parent / "data" / "bad_urdf"

# file -> (expected error class, key phrase of its message)
CASES = {
    "truncated.urdf": (UrdfValidationError, "not well-formed XML"),
    "billion_laughs.urdf": (UrdfValidationError, "DOCTYPE or entities"),
    "internal_entity.urdf": (UrdfValidationError, "DOCTYPE or entities"),
    "not_a_robot.urdf": (UrdfValidationError, "root element is <sdf>"),
    "empty_robot.urdf": (UrdfValidationError, "has no <link>"),
    "unnamed_robot.urdf": (UrdfValidationError, "<robot> has no name"),
    "negative_mass.urdf": (UrdfValidationError, "link 'l1' <inertial>: mass -2.0 kg is negative"),
    "massless_moving.urdf": (UrdfValidationError, "joint 'j1' moves no mass"),
    "negative_inertia.urdf": (UrdfValidationError, "negative principal moment"),
    "triangle_inequality.urdf": (UrdfValidationError, "triangle inequality"),
    "nan_origin.urdf": (UrdfValidationError, "joint 'j1' <origin xyz> = 'nan 0 0' is not finite"),
    "inf_inertia.urdf": (UrdfValidationError, "<inertia ixx> = 'inf' is not finite"),
    "bad_number.urdf": (UrdfValidationError, "<mass value> = 'heavy' is not 1 number"),
    "short_vector.urdf": (UrdfValidationError, "has 2 value(s), expected 3"),
    "zero_axis.urdf": (UrdfValidationError, "joint 'j1': the axis (0, 0, 0) is zero"),
    "inverted_limits.urdf": (UrdfValidationError, "limit lower 1.0 is not below upper -1.0"),
    "missing_limit.urdf": (UrdfValidationError, "a revolute joint needs <limit"),
    "negative_effort.urdf": (UrdfValidationError, "<limit effort> is negative"),
    "two_parents.urdf": (UrdfValidationError, "link 'l1' has two parents"),
    "cycle.urdf": (UrdfValidationError, "cycle"),
    "two_roots.urdf": (UrdfValidationError, "2 root links"),
    "duplicate_link.urdf": (UrdfValidationError, "link 'l1' is defined twice"),
    "duplicate_joint.urdf": (UrdfValidationError, "joint 'j1' is defined twice"),
    "missing_link.urdf": (UrdfValidationError, "child link 'ghost' does not exist"),
    "mimic.urdf": (InvalidUrdfError, "every movable joint is in a mimic group (j1, j2)"),
    "floating.urdf": (UrdfValidationError, "type 'floating' is refused"),
    "planar.urdf": (UrdfValidationError, "type 'planar' is refused"),
    "unknown_type.urdf": (UrdfValidationError, "unknown type 'ball'"),
    # A continuous joint is driven (tests/test_continuous.py); its limits are still checked.
    "continuous_negative_effort.urdf": (InvalidUrdfError, "Pinocchio refused the URDF"),
    "continuous_nan_velocity.urdf": (InvalidUrdfError, "Pinocchio refused the URDF"),
    "no_actuated_joint.urdf": (InvalidUrdfError, "no actuated joint"),
    "mesh_absolute.urdf": (UrdfValidationError, "resolves to /etc/passwd, outside"),
    "mesh_dotdot.urdf": (UrdfValidationError, "outside the URDF's folder"),
    "mesh_file_url.urdf": (UrdfValidationError, "resolves to /etc/passwd, outside"),
    "mesh_package_escape.urdf": (UrdfValidationError, "outside the URDF's folder"),
    "mesh_unknown_package.urdf": (UrdfValidationError, "package 'nowhere' not found"),
    "mesh_missing.urdf": (UrdfValidationError, "mesh 'meshes/none.stl' not found"),
    "mesh_http.urdf": (UrdfValidationError, "scheme 'http' is not supported"),
    "many_problems.urdf": (UrdfValidationError, "4 problems"),
    # <geometry> and its shapes
    "geometry_empty.urdf": (UrdfValidationError,
                            "link 'l1' <visual>: <geometry> holds no shape; put one <box>"),
    "geometry_two_shapes.urdf": (UrdfValidationError,
                                 "<geometry> holds 2 shapes (<box>, <sphere>)"),
    "geometry_capsule.urdf": (UrdfValidationError,
                              "link 'l1' <collision>: <capsule> is not a URDF shape"),
    "geometry_cone.urdf": (UrdfValidationError, "<cone> is not a URDF shape; use <box>"),
    "box_zero_side.urdf": (UrdfValidationError,
                           "<box size> (0.1, 0, 0.1) has a side that is not positive"),
    "cylinder_negative_radius.urdf": (UrdfValidationError,
                                      "<cylinder radius> -0.05 is not positive"),
    "sphere_zero_radius.urdf": (UrdfValidationError, "<sphere radius> 0 is not positive"),
    # meshes: scale and content (the files are in bad_meshes/)
    "mesh_zero_scale.urdf": (UrdfValidationError, "<mesh scale> (1, 0, 1) has a zero factor"),
    "mesh_empty.urdf": (UrdfValidationError,
                        "mesh 'bad_meshes/empty.stl': the file is empty, not a mesh"),
    "mesh_not_stl.urdf": (UrdfValidationError, "mesh 'bad_meshes/notes.stl': not an STL file"),
    "mesh_stl_truncated.urdf": (UrdfValidationError,
                                "header counts 4 triangles, which take 284 bytes, but the "
                                "file has 274"),
    "mesh_not_obj.urdf": (UrdfValidationError, "not an OBJ file: it has no vertex"),
    "mesh_not_ply.urdf": (UrdfValidationError, "not a PLY file"),
    "mesh_not_collada.urdf": (UrdfValidationError,
                              "not a Collada file: the root element is <svg>"),
    "mesh_collada_entity.urdf": (UrdfValidationError,
                                 "the Collada file declares a DOCTYPE or entities"),
    # mesh content that crashed (segfault) or hung Pinocchio's loader, assimp, when fuzzed
    "mesh_truncated_ply.urdf": (UrdfValidationError,
                                "the header's 4 'face' records need at least 244 bytes, but "
                                "the file has 237: it is truncated"),
    "mesh_index_out_of_range_ply.urdf": (UrdfValidationError,
                                         "a face names vertex 1000000, but the file has 4 "
                                         "vertices (0 to 3)"),
    "mesh_negative_index_ply.urdf": (UrdfValidationError, "a face names vertex -1"),
    "mesh_empty_face_ply.urdf": (UrdfValidationError,
                                 "face 0 has no vertex, which crashes assimp"),
    "mesh_tristrip_index_ply.urdf": (UrdfValidationError,
                                     "a triangle strip of its 'tristrips' element names "
                                     "vertex -2"),
    "mesh_texcoord_only_ply.urdf": (UrdfValidationError,
                                    "its 'face' element has no 'vertex_indices' list"),
    "mesh_list_count_negative_ply.urdf": (UrdfValidationError,
                                          "line 1 of its 'face' records has a list of '-1' "
                                          "numbers"),
    "mesh_huge_index_ply.urdf": (UrdfValidationError, "a vertex index of more than 12 digits"),
    "mesh_big_polygon_obj.urdf": (UrdfValidationError,
                                  "its face of 30000 vertices would take Pinocchio's loader "
                                  "minutes to triangulate"),
    "mesh_p_not_integer_dae.urdf": (UrdfValidationError,
                                    "a <triangles> has a <p> that holds 'a', not an integer"),
    "mesh_polylist_no_vcount_dae.urdf": (UrdfValidationError,
                                         "a <polylist> of 1 polygons has no <vcount> before "
                                         "its <p>"),
    "mesh_polylist_zero_vcount_dae.urdf": (UrdfValidationError,
                                           "a <polylist> has a <vcount> of '0'"),
    "mesh_node_cycle_dae.urdf": (UrdfValidationError,
                                 "node 'a' instances itself through <instance_node>"),
    "mesh_node_fanout_dae.urdf": (UrdfValidationError,
                                  "its scene expands through <instance_node> to 2.15e+09 "
                                  "nodes from 2, more than the cap of 100000"),
    "mesh_deep_nodes_dae.urdf": (UrdfValidationError,
                                 "its elements nest 8004 deep, more than the cap of 512"),
    "mesh_controller_cycle_dae.urdf": (UrdfValidationError,
                                       "controller 'c' takes its mesh from controllers that "
                                       "lead back to 'c', a cycle"),
}


#: Files refused only by what draws the arm (their visual mesh is not there).
DRAWN = {"mesh_missing.urdf"}


def test_corpus_and_cases_match():
    assert {p.name for p in CORPUS.glob("*.urdf")} == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_through_the_api(name):
    error_class, phrase = CASES[name]
    start = time.perf_counter()
    with pytest.raises(error_class) as info:
        robot = Robot.from_urdf(CORPUS / name, package_dirs=[CORPUS])
        assert name in DRAWN, "loaded"
        robot.visual_model  # noqa: B018 (what draws the arm needs its visual meshes)
    assert time.perf_counter() - start < 10.0  # a hang or the cubic parse: 35 s and more
    message = str(info.value)
    assert phrase in message
    assert str(CORPUS / name) in message  # names the file


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_through_the_cli(name, tmp_path, capsys):
    html = ["--html"] if name in DRAWN else []
    code = main(["run", "--urdf", str(CORPUS / name), "--package-dir", str(CORPUS),
                 "--out", str(tmp_path), "--quiet", *html])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and CASES[name][1] in err
    assert "Traceback" not in err
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "run.html").exists()


def test_all_problems_are_reported_together():
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(CORPUS / "many_problems.urdf")
    problems = info.value.problems
    assert len(problems) == 4
    assert any("axis" in p for p in problems)
    assert any("limit lower" in p for p in problems)
    assert any("negative" in p for p in problems)
    assert any("moves no mass" in p for p in problems)


def test_many_problems_are_one_error_line_and_debug_lists_them_all(tmp_path, capsys):
    argv = ["run", "--urdf", str(CORPUS / "many_problems.urdf"), "--out", str(tmp_path),
            "--quiet"]
    assert main(argv) == 2
    (line,) = capsys.readouterr().err.splitlines()
    problems = check_urdf_problems(CORPUS / "many_problems.urdf")
    assert line.startswith("error: ") and "4 problems in the URDF" in line
    assert line.endswith(f"the first: {problems[0]}")
    assert main(["--debug", *argv]) == 2
    listed = [x.strip() for x in capsys.readouterr().err.splitlines()]
    assert all(f"- {p}" in listed for p in problems[1:])


def check_urdf_problems(path):
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(path)
    return info.value.problems


def _chain(path, links, joint_type="revolute"):
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
                'iyz="0" izz="0.01"/></inertial>')
    parts = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, links):
        parts.append(f'<link name="l{i}">{inertial}</link><joint name="j{i}" '
                     f'type="{joint_type}"><parent link="l{i - 1}"/><child link="l{i}"/>'
                     '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
                     '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>')
    parts.append("</robot>")
    path.write_text("".join(parts))
    return path


def test_deep_chain_is_refused_before_pinocchio(tmp_path):
    """About 4000 links crash Pinocchio's recursive parser on an 8 MB stack."""
    path = _chain(tmp_path / "deep.urdf", 5000, "fixed")
    start = time.perf_counter()
    with pytest.raises(UrdfTooLargeError, match="5000 links, more than the cap of 512"):
        Robot.from_urdf(path)
    assert time.perf_counter() - start < 10.0  # a hang or the cubic parse: 35 s and more


def test_large_dof_is_refused_before_pinocchio(tmp_path):
    """createData needs about 64 nv^3 bytes: 4 GB at nv = 400."""
    path = _chain(tmp_path / "wide.urdf", 401)
    with pytest.raises(UrdfTooLargeError, match="400 actuated joints, more than the cap of 64"):
        Robot.from_urdf(path)


def test_size_cap(tmp_path):
    with pytest.raises(UrdfTooLargeError, match="more than the cap of 1000"):
        Robot.from_urdf(TABLE1_URDF, limits=UrdfLimits(max_file_bytes=1000))


def test_mesh_size_cap(tmp_path):
    (tmp_path / "big.stl").write_bytes(b"\0" * 2000)
    text = (CORPUS / "mesh_missing.urdf").read_text().replace("meshes/none.stl", "big.stl")
    (tmp_path / "arm.urdf").write_text(text)
    with pytest.raises(UrdfValidationError, match="2000 bytes, more than the cap of 1000"):
        Robot.from_urdf(tmp_path / "arm.urdf", limits=UrdfLimits(max_mesh_bytes=1000))


def test_a_long_chain_within_the_caps_loads(tmp_path):
    """500 links (cap 512), 60 of them driven: the gate walks it without recursion."""
    path = _chain(tmp_path / "long.urdf", 500, "fixed")
    path.write_text(path.read_text().replace('type="fixed"', 'type="revolute"', 60))
    start = time.perf_counter()
    robot = Robot.from_urdf(path)
    assert robot.nv == 60 and len(robot.link_names) >= 500
    assert time.perf_counter() - start < 10.0  # a hang or the cubic parse: 35 s and more


def test_too_many_visuals_are_refused_before_pinocchio(tmp_path):
    """Pinocchio's geometry parser grows with the cube of the visuals (4000 boxes: 35 s).

    1001 boxes and the Table 1 arm's own 4 visuals.
    """
    boxes = "".join(f'<visual><origin xyz="{i * 1e-3} 0 0"/><geometry>'
                    '<box size="0.01 0.01 0.01"/></geometry></visual>' for i in range(1001))
    path = tmp_path / "boxes.urdf"
    path.write_text(TABLE1_URDF.read_text().replace('<link name="link3">',
                                                    '<link name="link3">' + boxes, 1))
    start = time.perf_counter()
    with pytest.raises(UrdfTooLargeError, match="1005 <visual> elements, more than the cap"):
        Robot.from_urdf(path)
    assert time.perf_counter() - start < 10.0  # a hang or the cubic parse: 35 s and more
    assert Robot.from_urdf(path, limits=UrdfLimits(max_visuals=2000)).nv == 3


def _arm_with_visual(folder, geometry, mesh_name=None, mesh_bytes=b""):
    """The corpus's one-link arm with ``geometry`` in its <visual>, and maybe a mesh file."""
    if mesh_name:
        (folder / mesh_name).write_bytes(mesh_bytes)
    path = folder / "arm.urdf"
    path.write_text((CORPUS / "mesh_missing.urdf").read_text().replace(
        '<mesh filename="meshes/none.stl"/>', geometry))
    return path


_PLY_BODY = (b"element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             b"element face 1\nproperty list uchar int vertex_indices\nend_header\n"
             b"0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 2\n")
_ASCII_STL = (b"solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
              b"   vertex 0.1 0 0\n   vertex 0 0.1 0\n  endloop\n endfacet\nendsolid t\n")
_TETRAHEDRON = (CORPUS / "bad_meshes" / "tetrahedron.stl").read_bytes()


@pytest.mark.parametrize("name, data", [
    ("binary.stl", _TETRAHEDRON),
    # binary STL headers often start with "solid" too: the size decides
    ("solid_header.stl", b"solid exported".ljust(80, b" ") + _TETRAHEDRON[80:]),
    ("ascii.stl", _ASCII_STL),
    ("a.obj", b"# made by hand\r\nv 0 0 0\r\nv 0.1 0 0\r\nv 0 0.1 0\r\nf 1 2 3\r\n"),
    ("a.ply", b"ply\nformat ascii 1.0\ncomment made by hand\n" + _PLY_BODY),
])
def test_real_meshes_are_accepted_and_pinocchio_reads_them(tmp_path, name, data):
    path = _arm_with_visual(tmp_path, f'<mesh filename="{name}"/>', name, data)
    geometry = Robot.from_urdf(path).visual_model.geometryObjects
    assert len(geometry) == 1 and geometry[0].geometry.num_vertices >= 3


def test_a_negative_mesh_scale_is_a_mirror_and_accepted(tmp_path):
    """Pinocchio mirrors the vertices; meshcat scales by the transform, and three.js turns
    the faces of a transform of negative determinant, so the mirror draws right."""
    path = _arm_with_visual(tmp_path, '<mesh filename="t.stl" scale="-1 1 1"/>', "t.stl",
                            _TETRAHEDRON)
    visual = Robot.from_urdf(path).visual_model.geometryObjects[0]
    assert list(visual.meshScale) == [-1, 1, 1]


@pytest.mark.parametrize("geometry", ['<box size="0.1 0.2 0.3"/>', '<sphere radius="0.1"/>',
                                      '<cylinder radius="0.05" length="1e-3"/>'])
def test_primitives_of_positive_size_are_accepted(tmp_path, geometry):
    assert len(Robot.from_urdf(_arm_with_visual(tmp_path, geometry)).visual_model
               .geometryObjects) == 1


@pytest.mark.parametrize("name, data, phrase", [
    ("none.stl", b"\0" * 80 + b"\0\0\0\0", "a binary STL of no triangle"),
    ("nofacet.stl", b"solid t\nendsolid t\n", "starts with 'solid' as an ASCII STL does but "
                                              "has no 'facet'"),
    ("cut.stl", _ASCII_STL[:-12], "an ASCII STL with no 'endsolid'"),
    ("points.obj", b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n", "an OBJ file with no face"),
    ("binary.obj", b"v 0 0 0\0\0\nf 1 1 1\n", "it holds NUL bytes"),
    # assimp wants the format line second ("Missing format specification")
    ("late.ply", b"ply\ncomment first\nformat ascii 1.0\n" + _PLY_BODY, "not a PLY file"),
    ("stl.ply", _TETRAHEDRON, "not a PLY file"),
    ("empty.dae", b"", "the file is empty, not a mesh"),
    ("urdf.dae", (CORPUS / "mesh_missing.urdf").read_bytes(),
     "not a Collada file: the root element is <robot>"),
])
def test_mesh_content_that_is_not_the_suffix_is_refused(tmp_path, name, data, phrase):
    path = _arm_with_visual(tmp_path, f'<mesh filename="{name}"/>', name, data)
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(path)
    assert len(info.value.problems) == 1
    assert phrase in info.value.problems[0]
    assert info.value.problems[0].startswith(f"link 'l1' <visual>: mesh '{name}': ")


def test_every_geometry_problem_is_listed(tmp_path):
    geometry = ('<box size="0 0 1"/></geometry></visual><visual><geometry><capsule/><sphere '
                'radius="1"/></geometry></visual><visual><geometry><mesh filename="e.stl" '
                'scale="0 1 1"/>')
    path = _arm_with_visual(tmp_path, geometry, "e.stl", b"")
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(path)
    problems = info.value.problems
    assert len(problems) == 5, problems
    assert "has a side that is not positive" in problems[0]
    assert "<capsule> is not a URDF shape" in problems[1]
    assert "holds 2 shapes (<capsule>, <sphere>)" in problems[2]
    assert "has a zero factor" in problems[3]
    assert "the file is empty" in problems[4]


# --- mesh content Pinocchio's loader (assimp) would crash or stall on ----------------
# The corpus (CASES) holds the small crashing files; these are generated variants.

_TETRA_VERTICES = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
_TETRA_FACES = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]


def _ply_header(kind, vertices, faces, face_properties="property list uchar int vertex_indices\n",
                extra=""):
    return (f"ply\nformat {kind} 1.0\ncomment made by hand\nelement vertex {vertices}\n"
            "property float x\nproperty float y\nproperty float z\n" + extra
            + f"element face {faces}\n{face_properties}end_header\n").encode()


def _ply_binary(faces=_TETRA_FACES, endian="<", count="B", index="i", colors=False, extra=""):
    """A binary PLY of the tetrahedron's vertices and ``faces`` (any lengths)."""
    kinds = {"B": "uchar", "H": "ushort", "I": "uint", "i": "int"}
    properties = f"property list {kinds[count]} {kinds[index]} vertex_indices\n"
    properties += "property uchar red\nproperty uchar green\nproperty uchar blue\n" * colors
    kind = "binary_little_endian" if endian == "<" else "binary_big_endian"
    body = _TETRA_VERTICES.astype(endian + "f4").tobytes()
    for face in faces:
        body += struct.pack(f"{endian}{count}{len(face)}{index}", len(face), *face)
        body += b"\x80\x80\x80" * colors
    return _ply_header(kind, 4, len(faces), properties, extra) + body


def _ply_ascii(faces=_TETRA_FACES, newline="\n"):
    lines = [" ".join(f"{c:g}" for c in v) for v in _TETRA_VERTICES]
    lines += [" ".join(map(str, (len(f), *f))) for f in faces]
    header = _ply_header("ascii", 4, len(faces)).decode().replace("\n", newline)
    return (header + newline.join(lines) + newline).encode()


_STRIPS = (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
           b"property float y\nproperty float z\nelement tristrips 1\n"
           b"property list int int vertex_indices\nend_header\n"
           + _TETRA_VERTICES.astype("<f4").tobytes()
           + struct.pack("<i7i", 7, 0, 1, 2, -1, 1, 2, 3))  # -1 restarts the strip

_LOAD_VISUALS = """
import sys
from rnc.urdf.robot import Robot
for path in sys.argv[1:]:
    geometry = Robot.from_urdf(path).visual_model.geometryObjects
    print(len(geometry), geometry[0].geometry.num_vertices, flush=True)
"""

_REAL_PLY = {
    "triangles.ply": _ply_binary(),  # one numpy view of the faces
    "big_endian_quads.ply": _ply_binary([(0, 1, 2, 3), (0, 1, 3)], endian=">"),  # walked
    "colored.ply": _ply_binary([(0, 1, 2), (0, 1, 2, 3)], count="I", index="H", colors=True),
    "ascii.ply": _ply_ascii([(0, 1, 2, 3), (0, 1, 3), (0, 2, 3)], newline="\r\n"),
    "strips.ply": _STRIPS,
}


def test_real_ply_meshes_are_accepted_and_pinocchio_builds_them(tmp_path):
    """Accepted, then loaded in a child process: a gate that let a bad file through
    would crash the loader, and must not take the test run with it."""
    paths = []
    for name, data in _REAL_PLY.items():
        (tmp_path / name).mkdir()
        paths.append(_arm_with_visual(tmp_path / name, f'<mesh filename="{name}"/>', name,
                                      data))
        check_urdf(paths[-1])
    result = subprocess.run([sys.executable, "-c", _LOAD_VISUALS, *map(str, paths)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    loaded = [tuple(map(int, line.split())) for line in result.stdout.splitlines()]
    assert len(loaded) == len(paths)
    assert all(objects == 1 and vertices >= 3 for objects, vertices in loaded), loaded


def _dae(scene, library="", p="0 1 2"):
    """A Collada triangle, instanced by ``scene`` (a visual scene's content)."""
    return ('<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" '
            'version="1.4.1"><library_geometries><geometry id="g"><mesh><source id="p">'
            '<float_array id="pa" count="9">0 0 0 0.1 0 0 0 0.1 0</float_array>'
            '<technique_common><accessor source="#pa" count="3" stride="3"><param name="X" '
            'type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>'
            '</accessor></technique_common></source><vertices id="v"><input '
            'semantic="POSITION" source="#p"/></vertices><triangles count="'
            f'{len(p.split()) // 3}"><input semantic="VERTEX" source="#v" offset="0"/><p>{p}</p>'
            f'</triangles></mesh></geometry></library_geometries>{library}'
            f'<library_visual_scenes><visual_scene id="s">{scene}</visual_scene>'
            '</library_visual_scenes><scene><instance_visual_scene url="#s"/></scene>'
            '</COLLADA>').encode()


@pytest.mark.parametrize("name, data, phrase", [
    # binary PLY faces of several lengths are walked record by record
    ("walked.ply", _ply_binary([(0, 1, 2), (0, 1, 2, 9)]),
     "a face names vertex 9, but the file has 4 vertices"),
    ("walked_short.ply", _ply_binary([(0, 1, 2), (0, 1, 2, 3)], endian=">", colors=True)[:-2],
     "the header's 2 'face' records need at least"),
    ("uint_count.ply", _ply_binary([(0, 1, 2)], count="I")[:-16]
     + struct.pack("<I3i", 2**30, 0, 1, 2), "need at least 4294967"),
    ("texcoords.ply", _ply_header("binary_little_endian", 4, 1,
                                  "property list uchar int vertex_indices\n"
                                  "property list uchar float texcoord\n")
     + _TETRA_VERTICES.astype("<f4").tobytes() + struct.pack("<Bi B6f", 1, 0, 6, *[0.0] * 6),
     "face 0 has 6 texture coordinates for 1 vertices"),
    # assimp reads a comment that starts with a number as an element of that many records
    ("comment.ply", _ply_ascii().replace(b"comment made by hand", b"comment 3D model"),
     "'comment 3D model', reads to assimp as an element of 3 records"),
    # ... and an element it does not know as having the count its name starts with: none
    ("unknown.ply", _ply_binary(extra="element normals 4\nproperty float nx\n"),
     "'element normals 4', declares an element assimp does not know, which it reads as 0"),
    ("blank_header.ply", _ply_ascii().replace(b"property float y\n", b"\nproperty float y\n"),
     "line 6 of its header is blank"),
    ("blank_body.ply", _ply_ascii().replace(b"0.1 0 0\n", b"0.1 0 0\n\n"),
     "its records hold a blank line"),
    ("short_line.ply", _ply_ascii().replace(b"3 0 1 3", b"3 0 1"),
     "line 2 of its 'face' records has a list of '3' numbers, but not that many follow"),
    ("cut.ply", _ply_ascii()[:-9], "the header declares 8 records (lines), but the body has 7"),
    ("float_count.ply", _ply_ascii().replace(b"list uchar", b"list float"),
     "gives the list a count of a floating-point type"),
    ("no_faces.ply", _ply_binary([]), "it is a point cloud"),
    ("polygons.ply", _ply_binary([tuple(range(4)) * 60] * 2000, index="B"),
     "its 2000 faces of more than 4 vertices (the largest has 240) would take"),
    # Collada
    ("vcount.dae", _dae('<node><instance_geometry url="#g"/></node>').replace(
        b'<triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p>'
        b'</triangles>', b'<polylist count="1"><input semantic="VERTEX" source="#v" '
        b'offset="0"/><vcount>3.0</vcount><p>0 1 2</p></polylist>'),
     "a <polylist> has a <vcount> that holds '3.0', not an integer"),
    ("chain.dae", _dae('<node><instance_node url="#n0"/></node>', "<library_nodes>" + "".join(
        f'<node id="n{i}"><instance_node url="#n{i + 1}"/></node>' for i in range(600))
        + '<node id="n600"><instance_geometry url="#g"/></node></library_nodes>'),
     "its scene, with the nodes <instance_node> brings in, is 603 nodes deep"),
    ("instances.dae", _dae('<node><instance_geometry url="#g"/></node>' * 40,
                           p=" ".join(["0 1 2"] * 200_000)),
     "its scene instances 48 MB of primitive indices where the file holds 1.2 MB"),
    ("searches.dae", _dae('<node><instance_geometry url="#g"/><instance_node url="#x"/>'
                          '</node>' * 12_000),
     "make assimp search the scene's 12001 nodes 12000 times"),
])
def test_mesh_content_that_crashes_or_stalls_assimp_is_refused(tmp_path, name, data, phrase):
    path = _arm_with_visual(tmp_path, f'<mesh filename="{name}"/>', name, data)
    # Refused by counting, before any loader walks the file (its time: scripts/, not here).
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(path)
    assert len(info.value.problems) == 1
    assert phrase in info.value.problems[0], info.value.problems[0]
    assert info.value.problems[0].startswith(f"link 'l1' <visual>: mesh '{name}': ")
