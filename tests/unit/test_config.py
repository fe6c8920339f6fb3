"""Scenario schema and loader: built-ins load, bad input names file, line and field, round trips."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from kittingbot.config import (
    KLT_MODELS,
    Jitter,
    Scenario,
    apply_overrides,
    dump_scenario,
    list_builtin_scenarios,
    load_scenario,
    parse_scenario,
    schema_reference,
)
from kittingbot.config.schema import models
from kittingbot.core.errors import InputError

# Line numbers of MINIMAL matter: the tests below assert them.
MINIMAL = """\
name: mini
room:
  size_m: [6.0, 4.0]
tables:
  - name: t1
    centre_m: [2.0, 0.0]
    size_m: [1.2, 0.8, 0.78]
containers:
  - name: box
    model: RL-KLT 6147
    table: t1
    part: {kind: pipe, count: 3}
kit:
  compartments:
    - {slot: 1, part: pipe}
"""


def error_of(text: str, source: str = "mini.yaml") -> str:
    with pytest.raises(InputError) as info:
        parse_scenario(text, source)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(source)
    return message


def place(message: str) -> tuple[int, str]:
    """(line, dotted field) named by an error message."""
    match = re.match(r"^[^,]+, line (\d+), column \d+, field '([^']+)': ", message)
    assert match, message
    return int(match[1]), match[2]


def with_lines(text: str, after: int, *new: str) -> str:
    """``text`` with ``new`` lines inserted after line ``after`` (1-based)."""
    lines = text.splitlines()
    return "\n".join([*lines[:after], *new, *lines[after:]]) + "\n"


# ── built-in scenarios ────────────────────────────────────────────────────────────────────────────


def test_builtin_list_matches_the_shipped_files() -> None:
    folder = Path(__file__).parents[2] / "src/kittingbot/config/scenarios"
    assert list_builtin_scenarios() == sorted(p.stem for p in folder.glob("*.yaml"))
    assert "showcase" in list_builtin_scenarios()


@pytest.mark.parametrize("name", list_builtin_scenarios())
def test_every_builtin_loads_and_round_trips(name: str, tmp_path: Path) -> None:
    scenario = load_scenario(name)
    assert scenario.name == name
    assert parse_scenario(dump_scenario(scenario)) == scenario
    path = tmp_path / f"{name}.yaml"
    path.write_text(dump_scenario(scenario))
    assert load_scenario(path) == scenario
    assert load_scenario(str(path)) == scenario


def test_showcase_is_the_papers_supermarket() -> None:
    s = load_scenario("showcase")
    assert s.room.size_m == (10.0, 5.0)
    by_kind = {c.part.kind: c for c in s.containers}
    assert set(by_kind) == {"es1", "es2", "pipe"}
    t1, t2 = s.table(by_kind["es1"].table), s.table(by_kind["es2"].table)
    assert by_kind["pipe"].table == t2.name != t1.name
    assert t1.centre_m[0] < -3.5 and t2.centre_m[0] > 3.5  # opposite sides of the room
    assert all(0.75 <= t.size_m[2] <= 0.80 for t in s.tables)
    assert by_kind["es1"].insert is not None and by_kind["es2"].insert is not None
    assert by_kind["pipe"].insert is None  # pipes lie loose
    assert {c.slot: c.part for c in s.kit.compartments} == {1: "es1", 2: "es2", 3: "pipe"}
    assert abs(s.robot.start.x_m) < 0.5 and abs(s.robot.start.y_m) < 0.5
    reaches = [w.reach.container for w in s.workers if w.reach is not None]
    assert reaches == [by_kind["es1"].name]
    assert any(w.loop for w in s.workers)


def test_container_pose_in_world_by_hand() -> None:
    s = load_scenario("showcase")
    # es1_box: table1 at (-4.3, 0) with yaw 90°, offset (0, -0.1) in the table frame → world
    # (-4.3 + 0.1, 0); rim top at table height 0.78 + KLT height 0.147; x along world +y.
    T = s.T_world_container("es1_box")
    np.testing.assert_allclose(T[:3, 3], [-4.2, 0.0, 0.78 + 0.147], atol=1e-12)
    np.testing.assert_allclose(T[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)
    noise = Jitter(position_m=0.03, yaw_deg=3.0).sample(np.random.default_rng(1))
    T_noisy = s.T_world_container("es1_box", noise)
    # table x = world +y, table y = world -x
    np.testing.assert_allclose(T_noisy[:2, 3], [-4.2 - noise.dy_m, noise.dx_m], atol=1e-12)
    yaw = math.atan2(T_noisy[1, 0], T_noisy[0, 0])
    assert yaw == pytest.approx(math.pi / 2 + noise.dyaw)


def test_angles_are_degrees_in_the_file_radians_in_code() -> None:
    s = load_scenario("showcase")
    assert s.tables[0].yaw == pytest.approx(math.radians(s.tables[0].yaw_deg))
    np.testing.assert_allclose(s.robot.arm, np.radians(s.robot.arm_deg or [0, 0, 0, -90, 0, 90, 0]))
    assert s.robot.start.pose[2] == pytest.approx(math.radians(s.robot.start.yaw_deg))


# ── defaults ──────────────────────────────────────────────────────────────────────────────────────


def test_minimal_file_gets_the_documented_defaults() -> None:
    s = parse_scenario(MINIMAL)
    assert s.seed == 0 and s.description == "" and s.workers == ()
    assert s.robot.arm_deg is None  # the description's home pose
    np.testing.assert_allclose(s.robot.arm, s.robot.description.arm.pose("home"))
    assert s.robot.name == "kmr_iiwa"
    assert (s.robot.start.x_m, s.robot.start.y_m, s.robot.start.yaw_deg) == (0.0, 0.0, 0.0)
    assert (s.sim.timestep_s, s.sim.control_rate_hz, s.sim.realtime) == (0.002, 100.0, False)
    assert s.sim.steps_per_control == 5
    assert s.sensors.noise is True
    assert s.containers[0].jitter == Jitter(position_m=0.0, yaw_deg=0.0)
    assert s.containers[0].offset_m == (0.0, 0.0)


def test_every_field_is_documented_with_its_default() -> None:
    reference = schema_reference()
    for model in models(Scenario):
        assert model.__doc__, model
        assert f"## {model.__name__}" in reference
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no description"
            assert f"| `{name}` |" in reference
    assert "| `timestep_s` | number | 0.002 | 0.0001 … 0.02 |" in reference
    assert "| `speed_mps` | number | 1.0 | 0.3 … 1.8 |" in reference
    assert "| `size_m` | [number, number] | required | each 2 … 100 |" in reference
    assert "| `realtime` | bool | false |" in reference
    assert "| `name` | text | required |" in reference
    assert "| RL-KLT 6147 | 0.594 × 0.396 × 0.147 | 0.544 × 0.364 |" in reference


# ── bad input: one line naming file, line and field ───────────────────────────────────────────────


def test_unknown_top_level_key() -> None:
    message = error_of(MINIMAL + "colour: red\n")
    assert place(message) == (16, "colour")
    assert "unknown key" in message and "allowed here: name, description, seed" in message


def test_unknown_nested_key() -> None:
    message = error_of(with_lines(MINIMAL, 6, "    colour: red"))
    assert place(message) == (7, "tables[0].colour")
    assert "allowed here: name, centre_m, yaw_deg, size_m" in message


def test_unknown_key_in_inline_mapping() -> None:
    text = MINIMAL.replace("{kind: pipe, count: 3}", "{kind: pipe, count: 3, colour: red}")
    assert place(error_of(text)) == (12, "containers[0].part.colour")


def test_wrong_type() -> None:
    message = error_of(MINIMAL.replace("count: 3", "count: three"))
    assert place(message) == (12, "containers[0].part.count")
    assert message.endswith("expected a whole number, got 'three'")


def test_numbers_are_strict() -> None:
    quoted = error_of(MINIMAL.replace("[6.0, 4.0]", "['6.0', 4.0]"))
    assert place(quoted) == (3, "room.size_m[0]")
    assert "expected a number" in quoted
    boolean = error_of(MINIMAL.replace("count: 3", "count: true"))
    assert place(boolean) == (12, "containers[0].part.count")


def test_yaml_12_exponent_floats_are_numbers() -> None:
    s = parse_scenario(MINIMAL + "sim: {timestep_s: 1e-3}\n")
    assert s.sim.timestep_s == 0.001


def test_value_out_of_range() -> None:
    message = error_of(with_lines(MINIMAL, 12, "    jitter: {position_m: 0.5}"))
    assert place(message) == (13, "containers[0].jitter.position_m")
    assert message.endswith("must be at most 0.2, got 0.5")


def test_worker_speed_range() -> None:
    worker = [
        "workers:",
        "  - name: w",
        "    path_m: [[0.0, 1.5], [-2.0, 1.5]]",
        "    speed_mps: 2.5",
    ]
    message = error_of(with_lines(MINIMAL, 15, *worker))
    assert place(message) == (19, "workers[0].speed_mps")
    assert "at most 1.8" in message


def test_wrong_list_length() -> None:
    message = error_of(MINIMAL.replace("[1.2, 0.8, 0.78]", "[1.2, 0.8]"))
    assert place(message) == (7, "tables[0].size_m")
    assert message.endswith("expected 3 values, got 2")


def test_missing_required_key_points_at_its_parent() -> None:
    message = error_of(MINIMAL.replace("    size_m: [1.2, 0.8, 0.78]\n", ""))
    assert place(message) == (5, "tables[0].size_m")
    assert message.endswith("required key is missing")


def test_unknown_table_reference() -> None:
    message = error_of(MINIMAL.replace("table: t1", "table: t3"))
    assert place(message) == (11, "containers[0].table")
    assert message.endswith("unknown table 't3' (known: t1)")


def test_unknown_klt_model() -> None:
    message = error_of(MINIMAL.replace("RL-KLT 6147", "RL-KLT 9147"))
    assert place(message) == (10, "containers[0].model")
    assert "RL-KLT 6147" in message


def test_container_hanging_off_the_table() -> None:
    # The table is 0.8 m wide, the RL-KLT 6147 0.396 m: at y = 0.25 it overhangs 0.248 m.
    message = error_of(with_lines(MINIMAL, 11, "    offset_m: [0.0, 0.25]"))
    assert place(message) == (12, "containers[0].offset_m")
    assert "hangs 0.05 m over the edge of table 't1'" in message


def test_jitter_can_push_a_container_off_the_table() -> None:
    fits = with_lines(MINIMAL, 11, "    offset_m: [0.0, 0.19]")
    assert parse_scenario(fits).containers[0].offset_m == (0.0, 0.19)
    jittery = with_lines(MINIMAL, 11, "    offset_m: [0.0, 0.19]", "    jitter: {position_m: 0.02}")
    message = error_of(jittery)
    assert place(message) == (12, "containers[0].offset_m")
    assert "placement jitter" in message


def test_containers_must_not_overlap() -> None:
    second = [
        "  - name: box2",
        "    model: RL-KLT 3147",
        "    table: t1",
        "    offset_m: [0.4, 0.0]",
        "    part: {kind: pipe, count: 1}",
    ]
    message = error_of(with_lines(MINIMAL, 12, *second))
    assert place(message) == (16, "containers[1].offset_m")
    assert "overlap container 'box'" in message
    apart = [line.replace("[0.4, 0.0]", "[0.45, 0.0]") for line in second]
    assert len(parse_scenario(with_lines(MINIMAL, 12, *apart)).containers) == 2


def test_table_outside_the_room() -> None:
    message = error_of(MINIMAL.replace("[2.0, 0.0]", "[2.6, 0.0]"))
    assert place(message) == (6, "tables[0].centre_m")
    assert "reaches 0.20 m beyond the room's walls" in message


def test_robot_start_inside_a_table() -> None:
    message = error_of(MINIMAL + "robot:\n  start: {x_m: 1.2, y_m: 0.0}\n")
    assert place(message) == (17, "robot.start")
    assert "overlaps table 't1'" in message
    clear = parse_scenario(MINIMAL + "robot:\n  start: {x_m: 0.8, y_m: 0.0}\n")
    assert clear.robot.start.x_m == 0.8
    outside = error_of(MINIMAL + "robot:\n  start: {x_m: 0.0, y_m: 1.8}\n")
    assert place(outside) == (17, "robot.start")
    assert "reaches 0.12 m beyond the room's walls" in outside


def test_arm_outside_joint_limits() -> None:
    message = error_of(MINIMAL + "robot:\n  arm_deg: [0, 0, 0, -125, 0, 90, 0]\n")
    assert place(message) == (17, "robot.arm_deg[3]")
    assert "outside its range -120…120°" in message


def test_duplicate_kit_slot() -> None:
    message = error_of(MINIMAL + "    - {slot: 1, part: pipe}\n")
    assert place(message) == (16, "kit.compartments[1].slot")
    assert message.endswith("slot 1 is already used by compartments[0]")


def test_kit_needs_parts_in_stock() -> None:
    message = error_of(MINIMAL + "    - {slot: 2, part: es1}\n")
    assert place(message) == (16, "kit.compartments[1].part")
    assert "only 0 'es1' parts" in message


def test_worker_paths_stay_in_the_room_and_off_the_tables() -> None:
    head = ["workers:", "  - name: w"]
    outside = error_of(with_lines(MINIMAL, 15, *head, "    path_m: [[0.0, 1.5], [0.0, 1.9]]"))
    assert place(outside) == (18, "workers[0].path_m[1]")
    # Both waypoints are clear of the table (y ∈ [-0.4, 0.4]), the segment between crosses it.
    across = error_of(with_lines(MINIMAL, 15, *head, "    path_m: [[2.0, -1.2], [2.0, 1.2]]"))
    assert place(across) == (18, "workers[0].path_m[1]")
    assert "table 't1'" in across
    beside = with_lines(
        MINIMAL, 15, *head, "    path_m: [[1.0, 0.8], [2.7, 0.8]]", "    loop: true"
    )
    assert parse_scenario(beside).workers[0].path_length_m == pytest.approx(1.7)


def test_reach_needs_a_known_container_nearby_after_arrival() -> None:
    worker = [
        "workers:",
        "  - name: w",
        "    path_m: [[0.0, 1.0], [2.0, 0.9]]",
        "    speed_mps: 1.0",
    ]
    ok = with_lines(MINIMAL, 15, *worker, "    reach: {container: box, at_s: 3.0, duration_s: 5.0}")
    assert parse_scenario(ok).workers[0].reach is not None
    unknown = error_of(ok.replace("container: box", "container: bin"))
    assert place(unknown) == (20, "workers[0].reach.container")
    early = error_of(ok.replace("at_s: 3.0", "at_s: 1.0"))
    assert place(early) == (20, "workers[0].reach.at_s")
    far = error_of(ok.replace("[2.0, 0.9]", "[0.5, 1.5]"))
    assert place(far) == (18, "workers[0].path_m[1]")


def test_control_period_must_be_whole_timesteps() -> None:
    message = error_of(MINIMAL + "sim:\n  timestep_s: 0.002\n  control_rate_hz: 300.0\n")
    assert place(message) == (18, "sim.control_rate_hz")


def test_duplicate_names() -> None:
    message = error_of(
        MINIMAL.replace(
            "kit:",
            "  - {name: box, model: RL-KLT 3147, table: t1,"
            " offset_m: [0.4, 0.0], part: {kind: pipe, count: 1}}"
            "\nkit:",
        )
    )
    assert place(message) == (13, "containers[1].name")
    assert "already used by containers[0]" in message


def test_duplicate_yaml_key() -> None:
    message = error_of(with_lines(MINIMAL, 1, "name: again"))
    assert place(message) == (2, "name")
    assert message.endswith("duplicate key (first at line 1)")


def test_several_problems_name_the_first_and_count_the_rest() -> None:
    text = MINIMAL.replace("count: 3", "count: three").replace("[6.0, 4.0]", "[6.0, x]")
    message = error_of(text)
    assert place(message) == (3, "room.size_m[1]")
    assert message.endswith("(1 more problem in this file)")


def test_yaml_syntax_error() -> None:
    message = error_of(MINIMAL.replace("[1.2, 0.8, 0.78]", "[1.2, 0.8, 0.78"))
    assert re.match(r"^mini\.yaml, line 8, column \d+: YAML syntax error: ", message), message
    unsafe = error_of(MINIMAL + "seed: !!python/object/apply:os.getpid []\n")
    assert unsafe.startswith("mini.yaml, line 16, column 7: YAML tag 'tag:yaml.org,2002:python/")
    scalar = error_of(MINIMAL + "seed: !!python/name:os.getpid ''\n")
    assert scalar.startswith("mini.yaml, line 16, column 7: YAML syntax error: could not determine")
    tabbed = error_of(with_lines(MINIMAL, 2, "\tx: 1"))
    assert tabbed.startswith("mini.yaml, line 3, column 1: YAML syntax error")


def test_not_a_mapping_and_empty() -> None:
    listed = error_of("- a\n- b\n")
    assert listed == "mini.yaml, line 1: a scenario is a mapping of sections, got a list of 2 items"
    assert error_of("# nothing\n") == "mini.yaml: the file is empty"


def test_missing_file_directory_and_unknown_builtin(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(InputError, match=r"nope\.yaml: no such scenario file$"):
        load_scenario(missing)
    with pytest.raises(InputError, match="is a directory"):
        load_scenario(tmp_path)
    with pytest.raises(InputError, match=r"^unknown scenario 'nope' \(built-in: .*showcase"):
        load_scenario("nope")


def test_errors_from_a_file_name_its_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text(MINIMAL.replace("table: t1", "table: t3"))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert str(info.value).startswith(f"{path}, line 11, column 5, field 'containers[0].table'")


# ── models ────────────────────────────────────────────────────────────────────────────────────────


def test_models_are_frozen() -> None:
    s = parse_scenario(MINIMAL)
    with pytest.raises(ValidationError):
        s.seed = 3  # type: ignore[misc]
    assert all(isinstance(t, tuple) for t in (s.tables, s.containers, s.kit.compartments))
    for model in models(Scenario):
        assert issubclass(model, BaseModel)
        assert model.model_config.get("extra") == "forbid" and model.model_config.get("frozen")


def test_jitter_sample_is_seeded_and_bounded_by_bound_m() -> None:
    jitter = Jitter(position_m=0.03, yaw_deg=3.0)
    a = [jitter.sample(np.random.default_rng(7)) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(0)
    half = KLT_MODELS["RL-KLT 6147"].outer_m[0] / 2, KLT_MODELS["RL-KLT 6147"].outer_m[1] / 2
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
    worst = 0.0
    for _ in range(2000):
        n = jitter.sample(rng)
        assert abs(n.dx_m) <= 0.03 and abs(n.dy_m) <= 0.03 and abs(n.dyaw) <= math.radians(3.0)
        c, s = math.cos(n.dyaw), math.sin(n.dyaw)
        moved = corners @ np.array([[c, -s], [s, c]]).T + [n.dx_m, n.dy_m]
        worst = max(worst, float(np.max(np.linalg.norm(moved - corners, axis=1))))
    bound = jitter.bound_m(half)
    assert worst <= bound
    assert worst > 0.8 * bound  # the bound is not loose


def test_overrides_are_validated_and_name_the_override() -> None:
    s = load_scenario("showcase")
    t = apply_overrides(s, ["seed=7", "sim.timestep_s=0.001", "sensors.noise=false"])
    assert (t.seed, t.sim.timestep_s, t.sensors.noise) == (7, 0.001, False)
    assert s.seed == 0  # the original is untouched
    assert apply_overrides(s, ["containers[2].part.count=2"]).containers[2].part.count == 2
    with pytest.raises(InputError) as info:
        apply_overrides(s, ["sim.timestep_s=fast"])
    assert str(info.value) == (
        "override 'sim.timestep_s=fast', field 'sim.timestep_s': expected a number, got 'fast'"
    )
    with pytest.raises(InputError, match=r"field 'robot\.colour': unknown key"):
        apply_overrides(s, ["robot.colour=red"])
    with pytest.raises(InputError, match=r"'containers\[9\]' does not exist"):
        apply_overrides(s, ["containers[9].part.count=1"])
    with pytest.raises(InputError, match=r"expected key\.path=value"):
        apply_overrides(s, ["seed"])


def test_klt_names_and_sizes_match_the_container_assets() -> None:
    from kittingbot.assets import containers

    assert set(KLT_MODELS) == set(containers.KLT_MODELS)
    for name, size in KLT_MODELS.items():
        asset = containers.KLT_MODELS[name]
        assert size.outer_m == pytest.approx(
            (asset.outer_length, asset.outer_width, asset.height), abs=1e-12
        )
        assert size.inner_m == pytest.approx((asset.inner_length, asset.inner_width), abs=1e-12)


def test_inserts_hold_supports_only_and_fit_their_container() -> None:
    supports = MINIMAL.replace("kind: pipe", "kind: es1").replace("part: pipe", "part: es1")
    loose = error_of(supports)
    assert place(loose) == (9, "containers[0].insert")
    assert "slotted insert" in loose
    slotted = with_lines(supports, 12, "    insert: {slots: 6, pitch_m: 0.08}")
    assert parse_scenario(slotted).containers[0].insert is not None
    pipe = error_of(with_lines(MINIMAL, 12, "    insert: {slots: 6, pitch_m: 0.08}"))
    assert place(pipe) == (13, "containers[0].insert")
    crowded = error_of(slotted.replace("count: 3", "count: 7"))
    assert place(crowded) == (12, "containers[0].part.count")
    # 7 slots at 0.08 m need 0.56 m, the RL-KLT 6147 is 0.544 m long inside.
    long = error_of(slotted.replace("slots: 6", "slots: 7"))
    assert place(long) == (13, "containers[0].insert.pitch_m")
    assert "need 0.56 m, longer than the 0.54 m inside a RL-KLT 6147" in long


def test_the_scenario_checks_the_robot_against_its_description(tmp_path: Path) -> None:
    """Arm and pan-tilt start angles, kit slots and the robot's name are checked against the
    robot description, each error naming its field."""
    wrong_count = error_of(MINIMAL + "robot:\n  arm_deg: [0, 0, 0]\n")
    assert place(wrong_count)[1] == "robot.arm_deg" and "expected 7 values, got 3" in wrong_count
    tilt = error_of(MINIMAL + "robot:\n  ptu: {tilt_deg: 95}\n")
    assert place(tilt)[1] == "robot.ptu.tilt_deg" and "outside the range -30…90°" in tilt
    slot = error_of(MINIMAL.replace("{slot: 1, part: pipe}", "{slot: 4, part: pipe}"))
    assert place(slot)[1] == "kit.compartments[0].slot" and "carries 3 kit boxes" in slot
    unknown = error_of(MINIMAL + "robot:\n  name: r2d2\n")
    assert place(unknown)[1] == "robot.name" and "unknown robot 'r2d2'" in unknown


def test_yaml_anchors_aliases_and_merge_keys_point_where_used() -> None:
    text = MINIMAL.replace("    - {slot: 1, part: pipe}", "    - &c {slot: 1, part: pipe}")
    s = parse_scenario(text + "    - {<<: *c, slot: 2}\n    - {<<: *c, slot: 3}\n")
    assert [(c.slot, c.part) for c in s.kit.compartments] == [(1, "pipe"), (2, "pipe"), (3, "pipe")]
    aliased = error_of(text + "    - {slot: 2, part: pipe}\n    - *c\n")
    assert place(aliased) == (17, "kit.compartments[2].slot")
    merged = error_of(text + "    - {slot: 2, part: pipe}\n    - {<<: *c, part: pipe}\n")
    assert place(merged) == (17, "kit.compartments[2].slot")
