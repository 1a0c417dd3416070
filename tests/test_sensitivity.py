"""Sobol sensitivity (issue 12): indices of a metric to each sampled parameter."""

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from impulse_sweep.api import load_space
from impulse_sweep.cli import app
from impulse_sweep.errors import ConfigError, RunError
from impulse_sweep.sensitivity import COLUMNS, sobol_sensitivity

CONFIG = {
    "name": "sobol",
    "trajectory": {"start": [1.0, -0.35, 0.0], "end": [0.3, 0.6, 90.0], "duration": 0.3},
    "simulation": {"sampling_time": 0.01},
    "disturbance": {"time": 5.0},  # never reached in 0.3 s: its torque cannot matter
    "sweep": {"sample": {"n": 8, "params": {
        "payload.force": {"uniform": [0.0, 40.0]},
        "disturbance.torque1": {"uniform": [-5.0, 5.0]},
        "controller.impulse_mode": {"choice": ["instant", "hold"]},
    }}},
}  # fmt: skip


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "sobol.yaml"
    path.write_text(yaml.safe_dump(CONFIG, sort_keys=False))
    return path


def test_indices_per_parameter_from_one_batch(config):
    result = sobol_sensitivity(load_space(config), "peak_err_x", n=64)
    indices = result.indices.set_index("parameter")
    assert list(result.indices.columns) == list(COLUMNS)
    assert list(indices.index) == list(CONFIG["sweep"]["sample"]["params"])
    assert len(result.cases) == 64 * (3 + 2)  # n (d + 2) evaluations
    # A parameter the metric does not depend on: both indices exactly 0.
    assert indices.loc["disturbance.torque1", "first_order"] == 0.0
    assert indices.loc["disturbance.torque1", "total"] == 0.0
    # The payload drives the x error of the paper's arm; every interval holds its index.
    assert indices.loc["payload.force", "total"] > 0.5
    for name in ("first_order", "total"):  # BCa gives no interval where the index is exact
        varies = indices.drop(index="disturbance.torque1")
        assert (varies[f"{name}_low"] <= varies[name] + 1e-12).all()
        assert (varies[name] <= varies[f"{name}_high"] + 1e-12).all()
    again = sobol_sensitivity(load_space(config), "peak_err_x", n=64)
    assert again.indices[["first_order", "total"]].equals(result.indices[["first_order", "total"]])


def test_the_evaluated_cases_are_the_sampled_values(config):
    result = sobol_sensitivity(load_space(config), "peak_err_x", n=16)
    cases = result.cases
    assert cases["payload_force"].between(0.0, 40.0).all()
    assert set(cases["impulse_mode"]) == {"instant", "hold"}
    assert (cases["status"] == "ok").all()


def test_refusals(config, tmp_path):
    with pytest.raises(ConfigError, match="power of 2"):
        sobol_sensitivity(load_space(config), "peak_err_x", n=100)
    with pytest.raises(ConfigError, match="metric 'peak_err_z'"):
        sobol_sensitivity(load_space(config), "peak_err_z", n=16)
    with pytest.raises(ConfigError, match="sweep.sample"):
        sobol_sensitivity(load_space(config, ["sweep={}"]), "peak_err_x", n=16)
    diverging = ["sweep.sample.params.controller.position_gain={uniform: [0, 20000]}"]
    with pytest.raises(RunError, match="finite outputs"):
        sobol_sensitivity(load_space(config, diverging), "peak_err_x", n=16)


def test_the_command_writes_the_table_and_the_chart(config, tmp_path):
    out, plot = tmp_path / "s.csv", tmp_path / "s.png"
    args = ["sensitivity", str(config), "--metric", "rms_err_y", "--n", "16"]
    result = CliRunner().invoke(app, [*args, "--out", str(out), "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out)
    assert list(table.columns) == list(COLUMNS) and len(table) == 3
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "s.xlsx")])
    assert bad.exit_code == 2 and ".xlsx" in bad.output and not (tmp_path / "s.xlsx").exists()
    assert np.isfinite(table["total"]).all()
