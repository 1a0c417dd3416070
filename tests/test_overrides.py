"""How `--set` meets a sweep, and the YAML and message details around it.

Specification: sweep-runner issue section 1 (`--set` overrides the base config before expansion)
and engine issue section 7 (`simulate CONFIG --case N --set ...` runs one case). A `--set` on a
swept path would be overridden by the sweep in every case, so `validate` and `run` refuse it;
`simulate` and `plot` pin case N first and then apply `--set`, so there it takes effect.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from impulse_sweep import config, load_space, simulate_case
from impulse_sweep.api import load_case
from impulse_sweep.cli import app

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
SHORT = ["trajectory.duration=0.5", "simulation.t_end=0.5"]


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("command", ["validate", "run"])
def test_set_on_a_swept_path_is_refused(command, tmp_path):
    result = invoke(
        command, PAPER, "--set", "damping.K=1.9", *(["--out", tmp_path / "o"] * (command == "run"))
    )
    assert result.exit_code == 2
    assert "sweep.grid.damping.K" in result.output and "--set damping.K" in result.output
    assert not (tmp_path / "o").exists()


def test_set_on_a_component_of_a_swept_vector_is_refused():
    with pytest.raises(config.ConfigError, match="sweep.grid.damping.K"):
        load_space(PAPER, ["damping.K3=3.9"])


def test_load_case_pins_the_case_then_applies_set():
    # Case 57 of the paper's sweep is K = 1.9, Ts = 0.005 s (K outer, Ts inner, 3 values).
    pinned = load_case(PAPER, 57, SHORT).table()
    assert pinned["K1"].iloc[0] == pytest.approx(1.9) and pinned["sampling_time"].iloc[0] == 0.005
    overridden = load_case(PAPER, 57, [*SHORT, "damping.K=0.3"]).table()
    assert overridden["K1"].iloc[0] == 0.3  # the override of a swept path wins for one case
    assert overridden["sampling_time"].iloc[0] == 0.005  # the other swept value stays pinned


def test_load_case_equals_the_same_case_of_the_sweep_bit_for_bit():
    # Pinning must not change the case: the same parameters, so the same metrics.
    space = load_space(PAPER, SHORT)
    swept = simulate_case(space, 31).metrics
    alone = simulate_case(load_case(PAPER, 31, SHORT)).metrics
    assert np.array_equal(list(swept.values()), list(alone.values()))


def test_simulate_prints_the_requested_case_and_refuses_an_unknown_one():
    result = invoke(
        "simulate", PAPER, "--case", 57, "--json", *sum((["--set", s] for s in SHORT), [])
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["case_id"] == 57
    missing = invoke("simulate", PAPER, "--case", 60)
    assert missing.exit_code == 2 and "cases 0..59" in missing.output


def test_simulate_checks_the_whole_sweep(tmp_path):
    # Case 0 is fine, case 1's sampling time does not divide t_end: a bad config, as for run.
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.read_text().replace("[0.005, 0.01, 0.02]", "[0.005, 0.003]"))
    result = invoke("simulate", path)
    assert result.exit_code == 2
    assert "simulation.t_end" in result.output and "case 1" in result.output


@pytest.mark.parametrize(("text", "value"), [("1e-4", 1e-4), ("5E3", 5000.0), ("-2.5e+1", -25.0)])
def test_exponent_floats_are_numbers(text, value):
    # YAML 1.1 reads 1e-4 as a string; a config author means the number.
    assert config.parse_override(f"simulation.max_step={text}") == ("simulation.max_step", value)
    assert config.load_yaml(f"x: {text}") == {"x": value}


def test_a_bad_vector_entry_is_named_as_its_component(tmp_path):
    path = tmp_path / "c.yaml"
    arm = "{length: 0.5, centroid: 0.1, mass: 1.0, inertia: [1.0, 0.6, -0.1]}"
    path.write_text(PAPER.read_text().replace("arm: yang3r", f"arm: {arm}"))
    with pytest.raises(config.ConfigError) as error:
        config.load(path)
    assert "arm.inertia3: must be greater than 0 kg m^2 (got -0.1 kg m^2)" in str(error.value)
    assert "valid string" not in str(error.value)  # not the preset alternative of the union


def test_set_replaces_a_whole_sweep_group():
    loaded, _ = config.load(
        PAPER, ["sweep.zip={payload.force: [0, 20], payload.known: [true, false]}"]
    )
    assert list(loaded.sweep.zip) == ["payload.force", "payload.known"]
    assert len(load_space(PAPER, ["sweep.grid={damping.K: [0, 1]}"])) == 2


def test_simulate_json_of_a_diverged_case_is_valid_json_with_nulls():
    # Rotor inertias ten times the link inertias overshoot every correction: the case diverges.
    result = invoke("simulate", PAPER, "--json", "--set", "controller.rotor_inertia=[10, 6, 1]")
    assert result.exit_code == 0, result.output
    parsed = json.loads(result.output, parse_constant=lambda c: pytest.fail(f"not JSON: {c}"))
    assert parsed["status"] == "diverged" and parsed["peak_err_x"] is None


@pytest.mark.parametrize(
    ("axis", "says"),
    [
        ("{linspace: [0, 1, 1.0e300]}", "--max-cases"),
        ("{logspace: [0, 1, 20000000]}", "--max-cases"),
        ("{range: [0, 1.0e300, 1.0e-300]}", "more than 10^15 points"),
    ],
)
def test_a_huge_axis_is_refused_before_its_values_are_built(axis, says):
    # A typo in a point count must cost seconds: the count is checked from the spec alone.
    result = invoke("validate", PAPER, "--set", f"sweep.grid.damping.K={axis}")
    assert result.exit_code == 2 and says in result.output
    assert "Traceback" not in result.output


def test_two_axes_setting_one_field_are_refused():
    # damping.K sets K3 too: the later axis would silently overwrite the earlier one.
    result = invoke(
        "validate", PAPER, "--set", "sweep={grid: {damping.K3: [5, 6], damping.K: [0, 1]}}"
    )
    assert result.exit_code == 2
    assert "damping.K3 and damping.K both set K3" in result.output


def test_load_case_numbers_the_cases_of_a_replaced_sweep_group():
    # --set sweep.grid={...} reshapes the sweep that --case numbers, as sweep=... does.
    pinned = load_case(PAPER, 1, [*SHORT, "sweep.grid={payload.force: [0, 7]}"]).table()
    assert pinned["payload_force"].iloc[0] == 7.0 and len(pinned) == 1
