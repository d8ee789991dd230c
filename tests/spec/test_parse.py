"""oed.spec: every invalid spec is a SpecError naming the file, the key path and what was expected."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest
import yaml
from support import PROBLEMS

from oed.errors import OedError, SpecError
from oed.spec import Spec, load_spec, parse_spec
from oed.spec.enums import Criterion, Phase, QuadratureRule

PROBLEM_FILES = sorted(PROBLEMS.glob("*.yaml"))

#: A valid joint-space spec (every section present).
JOINT_SPACE = {
    "name": "joint",
    "phase": "com",
    "criterion": "E",
    "duration": 10.0,
    "robot": {"model": "panda", "sensor_frame": "panda_hand_tcp",
              "home": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]},
    "object": {"mass": 1.0, "com": [0.0, 0.0, 0.05], "inertia": [0.002, 0.002, 0.002]},
    "excitation": {"kind": "fourier", "harmonics": 5, "center": "free", "center_range": 0.5},
    "limits": {"margin": 0.05, "position": True, "table_height": 0.15},
    "noise": {"force": 0.05, "torque": 0.005},
    "quadrature": {"rule": "trapezoid", "nodes": 41},
    "solver": {"max_iter": 300, "tol": 1e-6, "hessian": "exact"},
    "multistart": {"starts": 8, "seed": 0},
    "output_rate": 1000,
}

#: A valid task-space spec (no robot).
TASK_SPACE = {
    "name": "task",
    "phase": "com",
    "duration": 10.0,
    "excitation": {"kind": "segments", "segments": 20, "omega_max": 1.0, "rest_to_rest": False},
    "quadrature": {"rule": "trapezoid", "nodes": 201},
}


def _with(base: dict, path: str, value) -> dict:
    """A deep copy of ``base`` with the dotted key ``path`` set to ``value``."""
    data = copy.deepcopy(base)
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = value
    return data


def _write(tmp_path: Path, data, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def _where(path: Path, key: str) -> str:
    """The regex prefix of a message about ``key`` in file ``path``."""
    return re.escape(f"{path}: {key}: ")


# --- valid specs --------------------------------------------------------------------------------


def test_base_specs_are_valid(tmp_path):
    joint = load_spec(_write(tmp_path, JOINT_SPACE, "joint.yaml"))
    assert isinstance(joint, Spec) and not joint.task_space
    assert joint.robot is not None and joint.robot.home[3] == -2.356
    assert joint.quadrature.nodes == 41 and joint.limits.table_height == 0.15
    task = parse_spec(copy.deepcopy(TASK_SPACE))
    assert task.task_space and task.robot is None
    assert task.source == "<spec>" and task.excitation.segments == 20


def test_defaults_of_a_minimal_spec(tmp_path):
    spec = load_spec(_write(tmp_path, {"excitation": {"kind": "segments"}}, "tiny_problem.yaml"))
    assert spec.name == "tiny_problem"  # the file's stem
    assert spec.phase is Phase.COM and spec.criterion is Criterion.E
    assert spec.duration == 10.0 and spec.gravity == (0.0, 0.0, -9.81)
    assert spec.quadrature.rule is QuadratureRule.TRAPEZOID
    assert spec.limits.table_height is None
    # a diagonal inertia given as three numbers becomes the full matrix
    assert spec.object.inertia == ((0.002, 0, 0), (0, 0.002, 0), (0, 0, 0.002))


def test_diagonal_inertia_is_expanded():
    spec = parse_spec(_with(TASK_SPACE, "object.inertia", [0.004, 0.005, 0.006]))
    assert spec.object.inertia == ((0.004, 0.0, 0.0), (0.0, 0.005, 0.0), (0.0, 0.0, 0.006))


# --- unknown keys -------------------------------------------------------------------------------


def test_unknown_top_level_key(tmp_path):
    path = _write(tmp_path, _with(JOINT_SPACE, "durration", 5.0))
    expected = _where(path, "durration") + "unknown key; valid keys here: .*duration"
    with pytest.raises(SpecError, match=expected):
        load_spec(path)


def test_unknown_nested_key(tmp_path):
    path = _write(tmp_path, _with(JOINT_SPACE, "limits.marginn", 0.1))
    expected = _where(path, "limits.marginn") + "unknown key; valid keys here: .*margin"
    with pytest.raises(SpecError, match=expected) as info:
        load_spec(path)
    assert info.value.source == str(path) and info.value.key == "limits.marginn"


def test_unknown_key_of_the_other_excitation_kind():
    # `segments` belongs to the task-space excitation; with kind fourier it is a typo, not ignored
    with pytest.raises(SpecError, match=r"^<spec>: excitation\.segments: unknown key"):
        parse_spec(_with(JOINT_SPACE, "excitation.segments", 20))


@pytest.mark.parametrize("section", ["quadrature", "solver", "multistart", "noise", "object", "robot"])
def test_unknown_key_in_every_section(section):
    with pytest.raises(SpecError, match=rf"^<spec>: {section}\.bogus: unknown key"):
        parse_spec(_with(JOINT_SPACE, f"{section}.bogus", 1))


# --- wrong types --------------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("duration", "ten", "expected a number, got 'ten'"),
    ("duration", True, "expected a number, got True"),
    ("excitation.harmonics", 2.5, "expected an integer, got 2.5"),
    ("limits.position", "yes", "expected true or false, got 'yes'"),
    ("limits.jerk", 1, "expected true or false, got 1"),
    ("quadrature.nodes", "many", "expected an integer, got 'many'"),
    ("object.com", [0.0, 0.0], "expected a list of 3 numbers, got [0.0, 0.0]"),
    ("gravity", "down", "expected a list of 3 numbers, got 'down'"),
    ("robot.sensor_frame", "", "expected a non-empty string, got ''"),
    ("robot.locked_joints", "panda_finger_joint1", "expected a list of joint names"),
    ("limits", [1, 2], "expected a mapping, got list"),
])
def test_wrong_types(tmp_path, key, value, expected):
    path = _write(tmp_path, _with(JOINT_SPACE, key, value))
    with pytest.raises(SpecError, match=_where(path, key) + re.escape(expected)):
        load_spec(path)


def test_quoted_yes_is_a_string_not_a_flag(tmp_path):
    text = yaml.safe_dump(JOINT_SPACE, sort_keys=False).replace("position: true", 'position: "yes"')
    path = _write(tmp_path, text)
    with pytest.raises(SpecError, match=_where(path, "limits.position") + "expected true or false"):
        load_spec(path)


# --- out of range -------------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("duration", -1.0, "expected a number > 0, got -1.0"),
    ("duration", 0, "expected a number > 0, got 0"),
    ("limits.margin", 0.95, "expected a number ≤ 0.9, got 0.95"),
    ("limits.margin", -0.1, "expected a number ≥ 0, got -0.1"),
    ("excitation.harmonics", 1, "expected an integer ≥ 2, got 1"),
    ("noise.force", 0, "expected a number > 0, got 0"),
    ("noise.torque", -0.01, "expected a number > 0, got -0.01"),
    ("solver.mu_init", 0, "expected a number > 0, got 0"),
    ("object.mass", 0.0, "expected a number > 0, got 0.0"),
    ("quadrature.nodes", 2, "expected an integer ≥ 3, got 2"),
    ("quadrature.order", 11, "expected an integer ≤ 10, got 11"),
    ("multistart.starts", 0, "expected an integer ≥ 1, got 0"),
    ("solver.tol", 0.0, "expected a number > 0, got 0.0"),
    ("duration", float("inf"), "expected a number, got inf"),
])
def test_out_of_range(tmp_path, key, value, expected):
    path = _write(tmp_path, _with(JOINT_SPACE, key, value))
    with pytest.raises(SpecError, match=_where(path, key) + re.escape(expected)):
        load_spec(path)


def test_bounds_are_inclusive_where_documented():
    assert parse_spec(_with(JOINT_SPACE, "limits.margin", 0.9)).limits.margin == 0.9
    assert parse_spec(_with(JOINT_SPACE, "limits.margin", 0)).limits.margin == 0.0
    assert parse_spec(_with(JOINT_SPACE, "excitation.harmonics", 2)).excitation.harmonics == 2


# --- invalid choices ----------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("phase", "mass", "expected one of com, inertia, full, got 'mass'"),
    ("criterion", "Z", "expected one of E, D, A, got 'Z'"),
    ("quadrature.rule", "midpoint", "expected one of trapezoid, simpson, gauss-legendre, got 'midpoint'"),
    ("excitation.kind", "spline", "expected one of fourier, bspline, segments, got 'spline'"),
    ("excitation.center", "middle", "expected one of free, home, got 'middle'"),
    ("solver.hessian", "bfgs", "expected one of exact, limited-memory, got 'bfgs'"),
    ("solver.barrier", "probing", "expected one of auto, monotone, adaptive, got 'probing'"),
    ("robot.model", "ur5", "expected one of panda, got 'ur5'"),
])
def test_invalid_choices(tmp_path, key, value, expected):
    path = _write(tmp_path, _with(JOINT_SPACE, key, value))
    with pytest.raises(SpecError, match=_where(path, key) + re.escape(expected)):
        load_spec(path)


def test_invalid_choice_in_memory_names_the_source():
    with pytest.raises(SpecError, match=r"^my-problem: criterion: expected one of E, D, A, got 'Z'$"):
        parse_spec(_with(TASK_SPACE, "criterion", "Z"), "my-problem")


# --- cross-key rules ----------------------------------------------------------------------------


def test_robot_in_a_task_space_spec(tmp_path):
    path = _write(tmp_path, _with(TASK_SPACE, "robot", {"model": "panda"}))
    with pytest.raises(SpecError, match=_where(path, "robot") + r"a task-space problem .*uses no robot"):
        load_spec(path)


def test_rest_to_rest_needs_two_segments():
    data = _with(_with(TASK_SPACE, "excitation.rest_to_rest", True), "excitation.segments", 1)
    with pytest.raises(SpecError, match=r"<spec>: excitation\.segments: expected at least 2 segments"):
        parse_spec(data)


def test_initial_orientation_must_be_a_unit_quaternion():
    with pytest.raises(SpecError, match=r"excitation\.initial_orientation: expected a unit quaternion"):
        parse_spec(_with(TASK_SPACE, "excitation.initial_orientation", [1.0, 1.0, 0.0, 0.0]))


@pytest.mark.parametrize(("inertia", "expected"), [
    # triangle inequality violated: 0.01 > 0.001 + 0.001
    ([0.001, 0.001, 0.01], "expected a physical inertia (positive, triangle inequality)"),
    ([[0.002, 0.0, 0.0], [0.0, 0.002, 0.0], [0.0, 0.0, 0.005]],
     "expected a physical inertia (positive, triangle inequality)"),
    ([0.002, -0.002, 0.002], "expected a physical inertia"),
    ([[0.002, 0.001, 0.0], [0.0, 0.002, 0.0], [0.0, 0.0, 0.002]], "expected a symmetric 3x3 matrix"),
    ([[0.002, 0.0], [0.0, 0.002]], "expected a symmetric 3x3 matrix"),
    ("heavy", "expected a symmetric 3x3 matrix"),
])
def test_non_physical_inertia(tmp_path, inertia, expected):
    path = _write(tmp_path, _with(JOINT_SPACE, "object.inertia", inertia))
    with pytest.raises(SpecError, match=_where(path, "object.inertia") + re.escape(expected)):
        load_spec(path)


def test_physical_off_diagonal_inertia_is_accepted():
    inertia = [[0.004, 0.001, 0.0], [0.001, 0.005, 0.0], [0.0, 0.0, 0.006]]
    spec = parse_spec(_with(TASK_SPACE, "object.inertia", inertia))
    assert spec.object.inertia[0][1] == spec.object.inertia[1][0] == 0.001


@pytest.mark.parametrize("home", [[0.0] * 6, [0.0] * 8, ["a"] * 7, 0.0])
def test_bad_robot_home_length(tmp_path, home):
    path = _write(tmp_path, _with(JOINT_SPACE, "robot.home", home))
    expected = _where(path, "robot.home") + re.escape(f"expected a list of 7 numbers, got {home!r}")
    with pytest.raises(SpecError, match=expected):
        load_spec(path)


def test_simpson_needs_odd_nodes(tmp_path):
    path = _write(tmp_path, _with(JOINT_SPACE, "quadrature", {"rule": "simpson", "nodes": 40}))
    expected = _where(path, "quadrature.nodes") + "Simpson's rule needs an odd number of nodes, got 40"
    with pytest.raises(SpecError, match=expected):
        load_spec(path)
    ok = parse_spec(_with(JOINT_SPACE, "quadrature", {"rule": "simpson", "nodes": 41}))
    assert ok.quadrature.rule is QuadratureRule.SIMPSON and ok.quadrature.nodes == 41


def test_gauss_legendre_nodes_multiple_of_order(tmp_path):
    quadrature = {"rule": "gauss-legendre", "nodes": 40, "order": 3}
    path = _write(tmp_path, _with(JOINT_SPACE, "quadrature", quadrature))
    expected = _where(path, "quadrature.nodes") + "expected a multiple of order=3, got 40"
    with pytest.raises(SpecError, match=expected):
        load_spec(path)
    ok = parse_spec(_with(JOINT_SPACE, "quadrature", {"rule": "gauss-legendre", "nodes": 42, "order": 3}))
    assert ok.quadrature.rule is QuadratureRule.GAUSS_LEGENDRE and ok.quadrature.order == 3


# --- files --------------------------------------------------------------------------------------


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "absent.yaml"
    with pytest.raises(SpecError, match=re.escape(f"{path}: cannot read the file")) as info:
        load_spec(path)
    assert info.value.key == ""


def test_invalid_yaml_names_the_line(tmp_path):
    path = _write(tmp_path, "name: broken\nphase: com\nexcitation: {kind: segments\nduration: 3\n")
    with pytest.raises(SpecError, match=re.escape(f"{path}: not valid YAML at line ") + r"\d+, column \d+"):
        load_spec(path)


def test_invalid_yaml_line_number_is_right(tmp_path):
    # the tab at the start of line 3 is a scanner error there
    path = _write(tmp_path, "name: broken\nphase: com\n\tduration: 3\n")
    with pytest.raises(SpecError, match=re.escape(f"{path}: not valid YAML at line 3, column 1")):
        load_spec(path)


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_empty_file(tmp_path, text):
    path = _write(tmp_path, text)
    with pytest.raises(SpecError, match=re.escape(f"{path}: the file is empty; expected a mapping")):
        load_spec(path)


def test_top_level_list(tmp_path):
    path = _write(tmp_path, "- name: a\n- phase: com\n")
    with pytest.raises(SpecError, match=re.escape(f"{path}: expected a mapping, got list")):
        load_spec(path)


@pytest.mark.parametrize(("data", "kind"), [(["a"], "list"), ("text", "str"), (3, "int")])
def test_parse_spec_rejects_non_mappings(data, kind):
    with pytest.raises(SpecError, match=rf"^<spec>: expected a mapping, got {kind}$"):
        parse_spec(data)


def test_spec_error_is_an_oed_error():
    err = SpecError("f.yaml", "limits.margin", "expected a number")
    assert isinstance(err, OedError)
    assert str(err) == "f.yaml: limits.margin: expected a number"
    assert str(SpecError("f.yaml", "", "empty")) == "f.yaml: empty"


# --- the shipped problems -----------------------------------------------------------------------


def test_problems_folder_is_not_empty():
    assert {p.name for p in PROBLEM_FILES} >= {"paper_com.yaml", "panda_com.yaml"}


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=lambda p: p.name)
def test_every_problem_loads_and_round_trips(path):
    spec = load_spec(path)
    raw = yaml.safe_load(path.read_text())
    assert spec.source == str(path)
    assert spec.name == raw.get("name", path.stem)
    assert spec.phase.value == raw["phase"] and spec.criterion.value == raw.get("criterion", "E")
    assert spec.duration == float(raw.get("duration", 10.0))
    assert spec.excitation.kind == raw["excitation"]["kind"]
    for key, value in raw["excitation"].items():
        assert getattr(spec.excitation, key) == (tuple(value) if isinstance(value, list) else value), key
    for section in ("noise", "multistart", "solver", "limits"):
        for key, value in raw.get(section, {}).items():
            assert getattr(getattr(spec, section), key) == value, f"{section}.{key}"
    quad = raw.get("quadrature", {})
    assert spec.quadrature.rule.value == quad.get("rule", "trapezoid")
    assert spec.quadrature.nodes == quad.get("nodes", 101)
    obj = raw.get("object", {})
    assert spec.object.mass == obj.get("mass", 1.0)
    assert spec.object.com == tuple(obj.get("com", (0.0, 0.0, 0.05)))
    assert spec.task_space == ("robot" not in raw)
    if "robot" in raw:
        for key, value in raw["robot"].items():
            assert getattr(spec.robot, key) == (tuple(value) if isinstance(value, list) else value), key
    assert spec.output_rate == float(raw.get("output_rate", 1000.0))


def test_paper_com_values():
    spec = load_spec(PROBLEMS / "paper_com.yaml")
    assert spec.task_space and spec.robot is None
    assert spec.name == "paper_com" and spec.phase is Phase.COM and spec.criterion is Criterion.E
    assert spec.excitation.segments == 20 and spec.excitation.omega_max == 1.0
    assert spec.excitation.rest_to_rest is False
    assert spec.quadrature.rule is QuadratureRule.GAUSS_LEGENDRE and spec.quadrature.nodes == 100
    assert spec.object.inertia == ((0.002, 0.0, 0.0), (0.0, 0.002, 0.0), (0.0, 0.0, 0.002))
    assert spec.noise.force == 0.5 and spec.noise.torque == 0.02


def test_panda_com_values():
    spec = load_spec(PROBLEMS / "panda_com.yaml")
    assert not spec.task_space
    assert spec.robot.model == "panda" and spec.robot.sensor_frame == "panda_hand_tcp"
    assert spec.robot.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert spec.robot.home == (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
    assert spec.excitation.kind == "fourier" and spec.excitation.harmonics == 5
    assert spec.excitation.center == "free" and spec.excitation.center_range == 0.5
    assert spec.limits.table_height == 0.15 and spec.limits.margin == 0.05
    assert spec.solver.tol == 1e-6 and spec.solver.hessian == "exact"


# --- found bugs (see the report) ----------------------------------------------------------------


@pytest.mark.parametrize("key", ["gravity", "object.com"])
def test_null_vector_is_rejected(key):
    expected = rf"^<spec>: {re.escape(key)}: expected a list of 3 numbers, got None$"
    with pytest.raises(SpecError, match=expected):
        parse_spec(_with(TASK_SPACE, key, None))


def test_null_initial_orientation_is_rejected():
    with pytest.raises(SpecError, match=r"^<spec>: excitation\.initial_orientation: expected"):
        parse_spec(_with(TASK_SPACE, "excitation.initial_orientation", None))


def test_non_utf8_file_is_a_spec_error(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: caf\xe9\nexcitation: {kind: segments}\n")
    with pytest.raises(SpecError, match=re.escape(f"{path}: ")):
        load_spec(path)


def test_bspline_excitation(tmp_path):
    data = _with(JOINT_SPACE, "excitation", {"kind": "bspline", "control_points": 6, "center": "home"})
    spec = load_spec(_write(tmp_path, data))
    assert spec.excitation.kind == "bspline" and spec.excitation.control_points == 6
    assert spec.excitation.center == "home" and not spec.task_space
    bad = _with(JOINT_SPACE, "excitation", {"kind": "bspline", "control_points": 0})
    path = _write(tmp_path, bad)
    with pytest.raises(SpecError, match=_where(path, "excitation.control_points")
                       + re.escape("expected an integer ≥ 1, got 0")):
        load_spec(path)
    # harmonics belongs to the Fourier series: an unknown key for a B-spline.
    wrong = _with(JOINT_SPACE, "excitation", {"kind": "bspline", "harmonics": 5})
    with pytest.raises(SpecError, match="excitation.harmonics"):
        load_spec(_write(tmp_path, wrong))


# --- shapes -------------------------------------------------------------------------------------


def test_a_plane_round_trips_as_a_plane_and_a_20_by_20_by_1_box_as_a_box():
    """The table is a plane, written back as {kind: plane, height}; the box a plane once travelled
    as (20 × 20 × 1 m, top at the plane's height) stays a box both ways."""
    from oed.spec import Shape, spec_to_dict

    obstacles = [{"kind": "plane", "height": 0.12},
                 {"kind": "box", "size": [20.0, 20.0, 1.0], "position": [0.0, 0.0, -0.38]}]
    spec = parse_spec({**JOINT_SPACE, "collision": {"obstacles": obstacles}})
    assert spec.collision.obstacles == (Shape.plane(0.12), Shape("box", (20.0, 20.0, 1.0), (0.0, 0.0, -0.38)))
    assert spec.collision.obstacles[0].kind == "plane" and spec.collision.obstacles[0].height == 0.12
    data = spec_to_dict(spec)
    assert data["collision"]["obstacles"] == [
        {"kind": "plane", "height": 0.12},
        {"kind": "box", "size": [20.0, 20.0, 1.0], "position": [0.0, 0.0, -0.38], "rpy": [0.0, 0.0, 0.0]}]
    again = parse_spec(yaml.safe_load(yaml.safe_dump(data)), "<again>")
    assert again.collision.obstacles == spec.collision.obstacles
    assert again == parse_spec(data, "<again>")


def test_a_plane_obstacle_takes_only_a_height_and_an_object_cannot_be_one():
    bad = {**JOINT_SPACE, "collision": {"obstacles": [{"kind": "plane", "height": 0.1, "size": [1, 1, 1]}]}}
    with pytest.raises(SpecError, match=r"collision\.obstacles\[0\]\.size: unknown key; valid keys here: "
                                        r"height, kind") as error:
        parse_spec(bad)
    assert error.value.key == "collision.obstacles[0].size"
    with pytest.raises(SpecError, match=r"collision\.obstacles\[0\]\.height: expected a number, got 'low'"):
        parse_spec({**JOINT_SPACE, "collision": {"obstacles": [{"kind": "plane", "height": "low"}]}})
    with pytest.raises(SpecError, match=r"object\.shape\.kind: expected one of box, cylinder, sphere, "
                                        r"got 'plane'"):
        parse_spec({**JOINT_SPACE, "object": {"mass": 1.0, "shape": {"kind": "plane", "height": 0.0}}})


def test_a_shape_refuses_what_it_cannot_be():
    from oed.spec import Shape

    with pytest.raises(ValueError, match="a plane is horizontal: build it with Shape.plane"):
        Shape("plane", (), (0.0, 0.0, 0.1), (0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"a box takes 3 size entries, got \(0.1, 0.2\)"):
        Shape("box", (0.1, 0.2))
    with pytest.raises(ValueError, match="a sphere has no height"):
        _ = Shape("sphere", (0.1,)).height


def test_the_spec_and_its_shapes_import_no_casadi_pinocchio_or_coal():
    """The spec layer stays light: a fresh interpreter that imports it and builds shapes has none of
    them (parse_spec still imports oed.design.nuisance for the effect names, issue 15 item 3)."""
    import subprocess
    import sys

    code = ("import sys, oed.spec as s; s.Shape.plane(0.1).height; s.Shape('box', (1, 2, 3)).inertia_about_centre(1); "
            "print(sorted(m for m in ('casadi', 'pinocchio', 'coal') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_key_given_twice_is_an_error_naming_it_and_its_line(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text((PROBLEMS / "paper_com.yaml").read_text() + "duration: 5.0\n")
    line = len(path.read_text().splitlines())
    with pytest.raises(SpecError, match=rf"twice\.yaml: not valid YAML at line {line}, column 1: "
                                        r"the key 'duration' is given twice \(each key once\)"):
        load_spec(path)


# --- collision.capsules ---------------------------------------------------------------------------


def test_collision_capsules_defaults_to_three_and_round_trips():
    """Three capsules per body (and capsule pairs per row) unless asked; 1, 2 or 3 written back as
    given, through YAML too."""
    from oed.spec import spec_to_dict

    assert parse_spec(JOINT_SPACE).collision.capsules == 3
    for capsules in (1, 2, 3):
        spec = parse_spec({**JOINT_SPACE, "collision": {"capsules": capsules}})
        assert spec.collision.capsules == capsules
        data = spec_to_dict(spec)
        assert data["collision"]["capsules"] == capsules
        again = parse_spec(yaml.safe_load(yaml.safe_dump(data)), "<again>")
        assert again.collision == spec.collision and again == parse_spec(data, "<again>")


@pytest.mark.parametrize("value", [0, 4, -1, 2.5, 3.0, "many", True, None, [2]])
def test_a_bad_collision_capsules_is_one_error_naming_the_key(value):
    with pytest.raises(SpecError, match=r"collision\.capsules: expected 1, 2 or 3 \(the collision proxy's "
                                        r"capsules at most per body and capsule pairs per row\), got ") as error:
        parse_spec({**JOINT_SPACE, "collision": {"capsules": value}})
    assert error.value.key == "collision.capsules"
    assert str(error.value).endswith(f"got {value!r}")
