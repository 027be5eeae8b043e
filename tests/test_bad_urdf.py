"""The corpus of bad URDFs: each refused clearly, fast, without a crash, via API and CLI.

The deep-chain and large-DOF files are generated here (they are large and regular).
"""

import time
from pathlib import Path

import pytest

from rnc.catalog import TABLE1_URDF
from rnc.cli import main
from rnc.exceptions import InvalidUrdfError, UrdfTooLargeError, UrdfValidationError
from rnc.robot import Robot
from rnc.urdf_validation import UrdfLimits, check_urdf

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
    "zero_mass_with_inertia.urdf": (UrdfValidationError, "zero mass with a non-zero inertia"),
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
    "mimic.urdf": (UrdfValidationError, "joint 'j2': <mimic> is refused"),
    "floating.urdf": (UrdfValidationError, "type 'floating' is refused"),
    "planar.urdf": (UrdfValidationError, "type 'planar' is refused"),
    "unknown_type.urdf": (UrdfValidationError, "unknown type 'ball'"),
    "continuous.urdf": (InvalidUrdfError, "j1 (continuous)"),
    "no_actuated_joint.urdf": (InvalidUrdfError, "no actuated joint"),
    "mesh_absolute.urdf": (UrdfValidationError, "resolves to /etc/passwd, outside"),
    "mesh_dotdot.urdf": (UrdfValidationError, "outside the URDF's folder"),
    "mesh_file_url.urdf": (UrdfValidationError, "resolves to /etc/passwd, outside"),
    "mesh_package_escape.urdf": (UrdfValidationError, "outside the URDF's folder"),
    "mesh_unknown_package.urdf": (UrdfValidationError, "package 'nowhere' not found"),
    "mesh_missing.urdf": (UrdfValidationError, "mesh 'meshes/none.stl' not found"),
    "mesh_http.urdf": (UrdfValidationError, "scheme 'http' is not supported"),
    "many_problems.urdf": (UrdfValidationError, "4 problems"),
}


def test_corpus_and_cases_match():
    assert {p.name for p in CORPUS.glob("*.urdf")} == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_through_the_api(name):
    error_class, phrase = CASES[name]
    start = time.perf_counter()
    with pytest.raises(error_class) as info:
        Robot.from_urdf(CORPUS / name, package_dirs=[CORPUS])
    assert time.perf_counter() - start < 2.0
    message = str(info.value)
    assert phrase in message
    assert str(CORPUS / name) in message  # names the file


@pytest.mark.parametrize("name", sorted(CASES))
def test_refused_through_the_cli(name, tmp_path, capsys):
    code = main(["run", "--urdf", str(CORPUS / name), "--package-dir", str(CORPUS),
                 "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and CASES[name][1] in err
    assert "Traceback" not in err
    assert not (tmp_path / "summary.json").exists()


def test_all_problems_are_reported_together():
    with pytest.raises(UrdfValidationError) as info:
        check_urdf(CORPUS / "many_problems.urdf")
    problems = info.value.problems
    assert len(problems) == 4
    assert any("axis" in p for p in problems)
    assert any("limit lower" in p for p in problems)
    assert any("negative" in p for p in problems)
    assert any("moves no mass" in p for p in problems)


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
    assert time.perf_counter() - start < 2.0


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
    assert time.perf_counter() - start < 2.0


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
    assert time.perf_counter() - start < 2.0
    assert Robot.from_urdf(path, limits=UrdfLimits(max_visuals=2000)).nv == 3
