"""The YAML config: schema defaults, broadcasting, `--set` overrides and round trips.

Specification: sweep-runner issue section 1 (config format, `--set`), engine issue (defaults).
The bad inputs of robustness issue section 1 are covered, through the CLI, in test_cli.py.
"""

from __future__ import annotations

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from impulse_sweep import config
from impulse_sweep.arm import YANG3R
from impulse_sweep.config import ConfigError

PAPER_TRAJECTORY = {"start": [1.0, -0.35, 0.0], "end": [0.3, 0.6, 90.0]}


def write(tmp_path, raw: dict, name: str = "c.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def minimal(**sections) -> dict:
    return {"name": "t", "trajectory": dict(PAPER_TRAJECTORY), **sections}


def test_only_name_and_trajectory_ends_are_required(tmp_path):
    loaded, _ = config.load(write(tmp_path, minimal()))
    assert loaded.arm == "yang3r"
    assert loaded.arm_spec().length == list(YANG3R.length)
    assert loaded.arm_spec().gravity == 9.81
    assert (loaded.trajectory.duration, loaded.trajectory.profile) == (2.0, "quintic")
    assert loaded.trajectory.elbow == "up"
    assert loaded.simulation.sampling_time == 0.005
    assert loaded.simulation.max_step == 0.001
    assert loaded.simulation.t_end is None  # resolved to the duration per case (test_cases)
    assert loaded.controller.rotor_inertia is None  # resolved to the link inertias
    assert (loaded.controller.position_gain, loaded.controller.impulse_mode) == (0.0, "instant")
    assert loaded.sweep.grid == {} and loaded.sweep.zip == {}


@pytest.mark.parametrize("missing", ["name", "trajectory", "trajectory.start", "trajectory.end"])
def test_name_and_trajectory_ends_have_no_default(tmp_path, missing):
    raw = minimal()
    section, _, field = missing.partition(".")
    if field:
        del raw[section][field]
    else:
        del raw[section]
    with pytest.raises(ConfigError, match=rf"c\.yaml: {missing}: Field required"):
        config.load(write(tmp_path, raw))


@pytest.mark.parametrize(
    ("section", "field", "value"),
    [
        ("damping", "K", 0.4),
        ("damping", "C", 0.25),
        ("controller", "rotor_inertia", 0.3),
        ("disturbance", "torque", -2.0),
    ],
)
def test_a_scalar_applies_to_all_three_joints(tmp_path, section, field, value):
    loaded, _ = config.load(write(tmp_path, minimal(**{section: {field: value}})))
    assert getattr(getattr(loaded, section), field) == [value] * 3


def test_an_explicit_arm_broadcasts_scalars_too(tmp_path):
    arm = {"length": 0.5, "centroid": 0.2, "mass": [1.0, 2.0, 3.0], "inertia": 0.1}
    loaded, _ = config.load(write(tmp_path, minimal(arm=arm)))
    assert loaded.arm_spec().length == [0.5] * 3
    assert loaded.arm_spec().mass == [1.0, 2.0, 3.0]
    assert loaded.arm_spec().gravity == 9.81


def test_per_joint_damping_may_mix_K_and_C_across_joints(tmp_path):
    raw = minimal(damping={"K": [0.1, None, None], "C": [None, 0.2, 0.3]})
    loaded, _ = config.load(write(tmp_path, raw))
    assert loaded.damping.K == [0.1, None, None]
    assert loaded.damping.C == [None, 0.2, 0.3]


@pytest.mark.parametrize(
    ("override", "section", "field", "expected"),
    [
        ("simulation.t_end=3", "simulation", "t_end", 3.0),
        ("damping.K=[0,0,3.9]", "damping", "K", [0.0, 0.0, 3.9]),
        ("damping.K=0.5", "damping", "K", [0.5] * 3),
        ("payload.known=true", "payload", "known", True),
        ("controller.impulse_mode=hold", "controller", "impulse_mode", "hold"),
        ("trajectory.end=[0.3, 0.6, 45]", "trajectory", "end", [0.3, 0.6, 45.0]),
        ("disturbance.force=[1.5, -2]", "disturbance", "force", [1.5, -2.0]),
    ],
)
def test_set_values_are_parsed_as_yaml(tmp_path, override, section, field, expected):
    loaded, _ = config.load(write(tmp_path, minimal()), [override])
    assert getattr(getattr(loaded, section), field) == expected


@pytest.mark.parametrize(
    ("override", "section", "field", "expected"),
    [
        ("damping.K3=2", "damping", "K", [0.1, 0.1, 2.0]),
        ("controller.rotor_inertia1=0.5", "controller", "rotor_inertia", [0.5, 0.6, 0.1]),
        ("disturbance.torque2=1.5", "disturbance", "torque", [0.0, 1.5, 0.0]),
        ("disturbance.force1=4", "disturbance", "force", [4.0, 0.0]),
        ("trajectory.end3=45", "trajectory", "end", [0.3, 0.6, 45.0]),
    ],
)
def test_set_on_a_component_changes_one_entry(tmp_path, override, section, field, expected):
    # Unset vectors take their resolved defaults (rotor inertia = the link inertias).
    loaded, _ = config.load(write(tmp_path, minimal(damping={"K": 0.1})), [override])
    assert getattr(getattr(loaded, section), field) == expected


def test_set_on_a_preset_arm_component_makes_the_arm_explicit(tmp_path):
    loaded, _ = config.load(write(tmp_path, minimal()), ["arm.mass2=4", "arm.gravity=0"])
    assert loaded.arm_spec().mass == [4.5, 4.0, 3.2]
    assert loaded.arm_spec().gravity == 0.0
    assert loaded.arm_spec().length == list(YANG3R.length)


def test_set_applies_in_order_and_later_wins(tmp_path):
    overrides = ["payload.force=1", "payload.force=2", "damping.K=[1, 1, 1]", "damping.K2=5"]
    loaded, _ = config.load(write(tmp_path, minimal()), overrides)
    assert loaded.payload.force == 2.0
    assert loaded.damping.K == [1.0, 5.0, 1.0]


def test_set_can_replace_the_sweep_or_add_an_axis(tmp_path):
    raw = minimal(sweep={"grid": {"damping.K": [0.0, 1.0]}})
    path = write(tmp_path, raw)
    replaced, _ = config.load(path, ["sweep={grid: {payload.force: [0, 10]}}"])
    assert list(replaced.sweep.grid) == ["payload.force"]
    added, _ = config.load(
        path, ["sweep.grid.payload.force=[0, 10]", "sweep.zip.disturbance.time=[1]"]
    )
    assert list(added.sweep.grid) == ["damping.K", "payload.force"]  # appended: innermost
    assert list(added.sweep.zip) == ["disturbance.time"]
    assert added.sweep.grid["payload.force"] == [0, 10]


def test_set_does_not_touch_the_file(tmp_path):
    path = write(tmp_path, minimal())
    before = path.read_bytes()
    config.load(path, ["payload.force=7", "sweep.grid.damping.K=[0, 1]"])
    assert path.read_bytes() == before


def test_the_returned_raw_mapping_holds_the_overrides(tmp_path):
    loaded, raw = config.load(write(tmp_path, minimal()), ["payload.force=7"])
    assert raw["payload"]["force"] == 7
    assert config.validate(raw, "raw") == loaded


@pytest.mark.parametrize(
    ("path", "expected"),
    [
        ("damping.K", ("damping.K", None)),
        ("damping.K3", ("damping.K", 2)),
        ("controller.rotor_inertia1", ("controller.rotor_inertia", 0)),
        ("disturbance.torque2", ("disturbance.torque", 1)),
        ("disturbance.force1", ("disturbance.force", 0)),
        ("disturbance.force2", ("disturbance.force", 1)),
        ("arm.length3", ("arm.length", 2)),
        ("simulation.sampling_time", ("simulation.sampling_time", None)),
    ],
)
def test_component_paths(path, expected):
    assert config.split_path(path) == expected


@pytest.mark.parametrize(
    "path", ["damping.K4", "damping.K0", "disturbance.force3", "payload.force1", "damping", "x.y"]
)
def test_paths_that_are_not_leaves_are_refused(path):
    with pytest.raises(ConfigError, match="unknown path"):
        config.split_path(path)


# Round trips: a config written back as YAML (what runner writes to config.yaml) loads to the
# same config, for any valid values.
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
nonnegative = st.floats(0.0, 1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(1e-6, 1e3, allow_nan=False, allow_infinity=False)
names = st.from_regex(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,15}", fullmatch=True).filter(
    lambda s: ".." not in s
)


@st.composite
def configs(draw) -> dict:
    damping = draw(
        st.one_of(
            st.just({}),
            st.builds(
                lambda k: {"K": k},
                st.one_of(nonnegative, st.lists(nonnegative, min_size=3, max_size=3)),
            ),
            st.builds(lambda c: {"C": c}, nonnegative),
        )
    )
    return {
        "name": draw(names),
        "trajectory": {
            "start": draw(st.lists(finite, min_size=3, max_size=3)),
            "end": draw(st.lists(finite, min_size=3, max_size=3)),
            "duration": draw(positive),
            "profile": draw(st.sampled_from(["quintic", "cubic"])),
        },
        "simulation": {"sampling_time": draw(positive), "max_step": draw(positive)},
        "controller": {
            "position_gain": draw(nonnegative),
            "impulse_mode": draw(st.sampled_from(["instant", "hold"])),
        },
        "damping": damping,
        "payload": {"force": draw(finite), "known": draw(st.booleans())},
        "disturbance": {
            "time": draw(nonnegative),
            "torque": draw(finite),
            "force": [draw(finite), draw(finite)],
        },
        "sweep": {
            "grid": {"damping.K": {"linspace": [0.0, draw(nonnegative), draw(st.integers(1, 9))]}}
        },
    }


@settings(deadline=None, max_examples=60)
@given(configs())
def test_dumped_config_loads_to_the_same_config(raw):
    loaded = config.validate(raw, "raw.yaml")
    text = yaml.safe_dump(loaded.model_dump(mode="json"), sort_keys=False)
    again = config.validate(yaml.safe_load(text), "again.yaml")
    assert again == loaded
    assert again.model_dump(mode="json") == loaded.model_dump(mode="json")


@settings(deadline=None, max_examples=100)
@given(
    st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False).filter(lambda v: "e" not in repr(v))
)
def test_set_carries_a_float_exactly(value):
    key, parsed = config.parse_override(f"payload.force={value!r}")
    assert (key, parsed) == ("payload.force", value)
