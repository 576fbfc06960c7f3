"""CASPR importer: robots from CASPR's real model files equal the packaged TOML data; references and errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from taut.errors import RobotModelError
from taut.robots import Pose, from_caspr, load_robot
from taut.robots.inertia import steiner_term

CASPR = Path(__file__).parent / "data" / "caspr"
MODELS = {"cogiro": "CoGiRo", "caroca": "CAROCA", "cable_robot_simulator": "The_Cable_Robot_Simulator"}


def files(stem: str) -> tuple[Path, Path]:
    return CASPR / f"{stem}_bodies.xml", CASPR / f"{stem}_cables.xml"


def poses(count: int, seed: int, centre: np.ndarray) -> Pose:
    rng = np.random.default_rng(seed)
    return Pose.from_euler_xyz(*(centre + rng.uniform(-1.0, 1.0, (count, 3))).T, *rng.uniform(-0.4, 0.4, (3, count)))


@pytest.mark.parametrize("name", MODELS)
def test_caspr_robot_equals_the_packaged_toml(name: str) -> None:
    imported, packaged = from_caspr(*files(MODELS[name])), load_robot(name, kind="spatial")
    batch = poses(25, 1, packaged.frame_anchors.mean(axis=0) * [1, 1, 0.5])
    np.testing.assert_array_equal(imported.lengths(batch), packaged.lengths(batch))
    np.testing.assert_array_equal(imported.structure_matrix(batch), packaged.structure_matrix(batch))
    np.testing.assert_array_equal(imported.t_min, packaged.t_min)
    np.testing.assert_array_equal(imported.t_max, packaged.t_max)
    assert imported.mass == packaged.mass
    np.testing.assert_array_equal(imported.center_of_mass, packaged.center_of_mass)
    np.testing.assert_array_equal(imported.gravity, packaged.gravity)
    if name == "cogiro":
        # CASPR places the description's products of inertia as tensor entries; the TOML flips their sign
        np.testing.assert_array_equal(imported.inertia, np.where(np.eye(3) == 1, packaged.inertia,
                                                                 -packaged.inertia))
    else:
        np.testing.assert_array_equal(imported.inertia, packaged.inertia)


def test_attachment_and_inertia_references(tmp_path: Path) -> None:
    """Platform locations relative to the centre of mass ("com") and an inertia about the joint ("joint")
    give the same robot as the joint-referenced, com-inertia original."""
    bodies, cables = files("CoGiRo")
    original = from_caspr(bodies, cables)
    com = original.center_of_mass
    text = cables.read_text().replace('attachment_reference="joint"', 'attachment_reference="com"')

    def shift(match: re.Match[str]) -> str:
        values = np.array(match.group(2).split(), dtype=float) - com
        return f"{match.group(1)}{' '.join(repr(float(v)) for v in values)}{match.group(3)}"

    text = re.sub(r"(<link>1</link>\s*<location>)([^<]*)(</location>)", shift, text)
    (tmp_path / "cables.xml").write_text(text)
    about_joint = original.inertia + steiner_term(original.mass, com)
    body_text = bodies.read_text().replace('ref="com"', 'ref="joint"')
    for key, (i, j) in {"Ixx": (0, 0), "Iyy": (1, 1), "Izz": (2, 2), "Ixy": (0, 1), "Ixz": (0, 2),
                        "Iyz": (1, 2)}.items():
        body_text = re.sub(f"<{key}>[^<]*</{key}>", f"<{key}>{float(about_joint[i, j])!r}</{key}>", body_text)
    (tmp_path / "bodies.xml").write_text(body_text)
    shifted = from_caspr(tmp_path / "bodies.xml", tmp_path / "cables.xml")
    np.testing.assert_allclose(shifted.platform_anchors, original.platform_anchors, atol=1e-15)
    np.testing.assert_allclose(shifted.inertia, original.inertia, atol=1e-12)
    batch = poses(10, 2, np.array([0.0, 0.0, 2.0]))
    np.testing.assert_allclose(shifted.structure_matrix(batch), original.structure_matrix(batch), atol=1e-14)


def test_other_cable_sets_and_names() -> None:
    gazebo = from_caspr(*files("CAROCA"), cable_set="gazebo_sim")
    np.testing.assert_array_equal(gazebo.frame_anchors[0], [-3.5, -2.0, 3.5])
    assert gazebo.cable_names == tuple(str(k) for k in range(1, 9)) and gazebo.name == "Large Platform (Gazebo sim)"
    normal = from_caspr(*files("The_Cable_Robot_Simulator"), cable_set="normal", name="crs")
    assert normal.name == "crs"
    np.testing.assert_array_equal(normal.platform_anchors[1], [-1.4, 0.5, 0.7])


def test_unknown_cable_set_is_refused_listing_the_known_ones() -> None:
    with pytest.raises(RobotModelError, match=re.escape("unknown cable set 'IROS'; the file has ['original', "
                                                        "'with_rotating_pulleys', 'gazebo_sim']")):
        from_caspr(*files("CAROCA"), cable_set="IROS")


def test_screw_driven_pulleys_are_refused_naming_the_cable(tmp_path: Path) -> None:
    """Swivel pulleys are read (tests/test_kinematics.py); CASPR's screw-driven ones are not modelled."""
    text = files("CAROCA")[1].read_text().replace("base_rotating_pulley>", "screw_base_rotating_pulley>")
    (tmp_path / "cables.xml").write_text(text)
    with pytest.raises(RobotModelError, match=r"cable set 'with_rotating_pulleys', <cable_ideal name='1'>: taut "
                                              r"models a straight cable .* found <screw_base_rotating_pulley>"):
        from_caspr(files("CAROCA")[0], tmp_path / "cables.xml", cable_set="with_rotating_pulleys")


@pytest.mark.parametrize(("which", "old", "new", "message"), [
    ("bodies", 'type="SPATIAL_EULER_XYZ"', 'type="S_EULER_XYZ"', "joint type 'S_EULER_XYZ'"),
    ("bodies", 'ref="com"', 'ref="centre"', "<inertia ref='centre'>"),
    ("bodies", "<mass>91.058</mass>", "<mass>heavy</mass>", "<mass> must hold 1 numbers, got 'heavy'"),
    ("bodies", "<mass>91.058</mass>", "<mass>-1</mass>", "mass must be > 0 kg"),
    # Python's float() reads these two; CASPR's MATLAB does not, so neither does taut
    ("bodies", "<mass>91.058</mass>", "<mass>1_000</mass>", "<mass> must hold 1 numbers, got '1_000' ('1_000' is not"),
    ("cables", "<force_max>", "<force_max>\u0665", "<force_max> must hold 1 numbers, got '\u0665"),
    ("bodies", "<Iyy>35.982</Iyy>", "<Iyy>-35.982</Iyy>", "inertia is not positive definite"),
    ("bodies", "<location>0.0 0.0 0.0</location>", "<location>0.0 0.0 1.0</location>",
     "<parent><location> must be 0 0 0"),
    ("bodies", "</links>", '<link_rigid num="2" name="arm"/></links>', "found <link_rigid>, <link_rigid>"),
    ("cables", 'attachment_reference="joint"', 'attachment_reference="base"', "attachment_reference 'base'"),
    ("cables", ('<cable_ideal name="cable 1"', "</cable_ideal>"), ('<cable_linear_spring name="cable 1"',
                                                                 "</cable_linear_spring>"), "taut models ideal cables"),
    ("cables", "<location>-7.1775 -5.4361 5.3911</location>", "<location>-7.1775 -5.4361</location>",
     "<location> must hold 3 numbers"),
    ("cables", "<link>0</link>", "<link>1</link>", "needs one attachment on link 0 and one on link 1"),
    ("cables", "<force_min>100.0</force_min>", "<force_min>nan</force_min>", "t_min contains NaN"),
    ("cables", "<force_min>100.0</force_min>", "<force_min>6000</force_min>", "t_min > t_max for cable 'cable 1'"),
    ("cables", 'default_cable_set="original"', "", "no cable_set given and the file has no default_cable_set"),
    ("cables", "</cables>", "", "not well-formed XML"),
])
def test_malformed_caspr_files_are_refused_naming_the_element(tmp_path: Path, which: str, old: str | tuple,
                                                              new: str | tuple, message: str) -> None:
    bodies, cables = files("CoGiRo")
    target = bodies if which == "bodies" else cables
    text = target.read_text()
    for before, after in zip(*((old,), (new,)) if isinstance(old, str) else (old, new)):
        assert before in text
        text = text.replace(before, after, 1)
    (tmp_path / target.name).write_text(text)
    paths = [tmp_path / bodies.name if which == "bodies" else bodies,
             tmp_path / cables.name if which == "cables" else cables]
    with pytest.raises(RobotModelError, match=re.escape(message)):
        from_caspr(*paths)


def test_missing_file_is_a_file_not_found_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no CASPR file"):
        from_caspr(tmp_path / "none_bodies.xml", files("CoGiRo")[1])
