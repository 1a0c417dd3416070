"""The selection language of results (impulse_sweep.results.select).

Specification: constraints ``COLUMN OP NUMBER`` (OP one of <=, <, >=, >) parsed without eval,
their column resolved as a where expression resolves it, their relative violation
``max(0, value - bound) / max(|bound|, 1e-12)`` (mirrored for >= and >); `aggregate`'s
statistics over the ok cases of each group, checked against plain NumPy on frames with
diverged and errored rows; every bad expression a SelectionError naming it and the allowed
form, in the library's words (no command-line flags).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from impulse_sweep.errors import SelectionError
from impulse_sweep.results import (
    OPERATORS,
    Constraint,
    aggregate,
    group_by,
    parse_constraint,
    parse_stats,
    parse_where,
    select,
)


def cases_frame() -> pd.DataFrame:
    """A small cases table: a K x Ts sweep crossed with payload known, one case diverged."""
    rows = []
    for k in (0.0, 0.9, 1.9):
        for ts in (0.005, 0.01):
            for known in (False, True):
                rows.append({"damping_K": k, "simulation_sampling_time": ts,
                             "payload_known": known})  # fmt: skip
    frame = pd.DataFrame(rows)
    n = len(frame)
    frame.insert(0, "case_id", np.arange(n))
    frame["K1"] = frame["K2"] = frame["K3"] = frame["damping_K"]
    frame["sampling_time"] = frame["simulation_sampling_time"]
    frame["payload_force"] = 20.0
    frame["peak_err_x"] = np.linspace(1e-3, 5e-3, n)
    frame["correction_impulse"] = np.linspace(80.0, 140.0, n)
    frame["status"] = "ok"
    frame.loc[3, "status"] = "diverged"
    frame.loc[3, ["peak_err_x", "correction_impulse"]] = np.nan
    return frame


def no_flags(error: pytest.ExceptionInfo) -> None:
    assert "--" not in str(error.value), f"a CLI flag in a library message: {error.value}"


# --- parse_constraint ----------------------------------------------------------------------

columns = st.from_regex(
    r"[A-Za-z_][A-Za-z0-9_]{0,10}(\.[A-Za-z_][A-Za-z0-9_]{0,10})?", fullmatch=True
)
bounds = st.floats(allow_nan=False, allow_infinity=False)
spaces = st.text(" \t", max_size=3)


@settings(deadline=None)
@given(column=columns, op=st.sampled_from(OPERATORS), bound=bounds, ws=st.tuples(*[spaces] * 4))
def test_constraint_parses_every_operator_with_any_spacing(column, op, bound, ws):
    text = f"{ws[0]}{column}{ws[1]}{op}{ws[2]}{bound!r}{ws[3]}"
    constraint = parse_constraint(text)
    assert (constraint.column, constraint.op) == (column, op)
    assert constraint.bound == bound


@pytest.mark.parametrize(
    "text, value",
    [("x<=1", 1.0), ("x < -2.5", -2.5), ("x >= 1e-3", 0.001), ("x > +.5", 0.5), ("x>=3E2", 300.0)],
)
def test_constraint_bound_forms(text, value):
    assert parse_constraint(text).bound == value


@pytest.mark.parametrize(
    "text",
    [
        "x = 1",
        "x == 1",
        "x <= abc",
        "<= 1",
        "x << 1",
        "x =< 1",
        "x => 1",
        "x <= 1 <= 2",
        "1 <= x",
        "x <=",
        "x",
        "",
        "x <= inf",
        "x <= nan",
        "x <= 1,5",
        "x y <= 1",
        "__import__('os').system('true') <= 1",
        "x <= __import__('os').getpid()",
    ],
)
def test_constraint_bad_forms_name_the_expression_and_the_allowed_form(text):
    with pytest.raises(SelectionError) as error:
        parse_constraint(text)
    assert repr(text) in str(error.value)
    assert "COLUMN OP NUMBER" in str(error.value)
    for op in OPERATORS:
        assert op in str(error.value)
    no_flags(error)


def test_constraint_unknown_or_non_numeric_column():
    frame = cases_frame()
    with pytest.raises(SelectionError, match="'nope'") as error:
        parse_constraint("nope <= 1", frame)
    assert "nope <= 1" in str(error.value) and "peak_err_x" in str(error.value)  # lists columns
    no_flags(error)
    with pytest.raises(SelectionError, match="not numeric"):
        parse_constraint("status <= 1", frame)
    unresolved = parse_constraint("nope <= 1")  # without cases, resolved when evaluated
    with pytest.raises(SelectionError, match="'nope'"):
        unresolved.violation(frame)


@pytest.mark.parametrize(
    "name, value",
    [
        ("peak_err_x", 0.001),  # a metric
        ("damping_K", 0.9),  # a column
        ("damping.K", 0.9),  # a swept config path
        ("simulation.sampling_time", 0.01),
        ("payload.force", 20.0),  # a config path that is not swept
        ("damping.K2", 0.9),  # a component
    ],
)
def test_constraint_columns_resolve_as_where_does(name, value):
    frame = cases_frame()
    _, pinned = select(frame, [f"{name}={value}"])
    assert parse_constraint(f"{name} <= {value}", frame).column == next(iter(pinned))


def test_config_path_of_a_vector_resolves_only_when_its_components_agree():
    frame = cases_frame().drop(columns="damping_K")
    assert parse_constraint("damping.K >= 0", frame).column == "K1"
    frame.loc[0, "K3"] = 5.0
    with pytest.raises(SelectionError, match="differs between the components K1, K2, K3"):
        parse_constraint("damping.K >= 0", frame)


def test_constraint_refuses_an_unknown_operator_or_a_bound_that_is_not_finite():
    with pytest.raises(SelectionError, match="COLUMN OP NUMBER"):
        Constraint("x", "==", 1.0)
    with pytest.raises(SelectionError, match="not finite"):
        Constraint("x", "<=", math.inf)


# --- values, satisfied, violation ------------------------------------------------------------


def one_column(values) -> pd.DataFrame:
    return pd.DataFrame({"peak_err_x": np.asarray(values, dtype=float)})


@pytest.mark.parametrize(
    "text, values, expected",
    [
        # By hand: (0.0015 - 0.001) / 0.001 = 0.5; a value within the bound violates by 0.
        ("peak_err_x <= 0.001", [0.0005, 0.001, 0.0015, 0.003], [0.0, 0.0, 0.5, 2.0]),
        ("peak_err_x < 0.001", [0.0005, 0.001, 0.0015], [0.0, 0.0, 0.5]),
        # (-2 - (-3)) / |-2| = 0.5
        ("peak_err_x >= -2", [-1.0, -2.0, -3.0], [0.0, 0.0, 0.5]),
        ("peak_err_x > 4", [5.0, 4.0, 3.0, 0.0], [0.0, 0.0, 0.25, 1.0]),
        # A bound of 0 is relative to 1e-12.
        ("peak_err_x <= 0", [-1.0, 0.0, 1e-12, 3e-12], [0.0, 0.0, 1.0, 3.0]),
    ],
)
def test_violation_is_relative_to_the_bound(text, values, expected):
    constraint = parse_constraint(text)
    frame = one_column(values)
    assert_array_equal(constraint.values(frame), values)
    assert_allclose(constraint.violation(frame), expected, rtol=1e-12, atol=0)


def test_strict_and_non_strict_bounds_differ_only_at_the_bound():
    frame = one_column([1.0, 2.0, 3.0, np.nan])
    assert parse_constraint("peak_err_x <= 2").satisfied(frame).tolist() == [1, 1, 0, 0]
    assert parse_constraint("peak_err_x < 2").satisfied(frame).tolist() == [1, 0, 0, 0]
    assert parse_constraint("peak_err_x >= 2").satisfied(frame).tolist() == [0, 1, 1, 0]
    assert parse_constraint("peak_err_x > 2").satisfied(frame).tolist() == [0, 0, 1, 0]
    for op in OPERATORS:  # on the bound the violation is 0, strict or not; NaN stays unknown
        violation = parse_constraint(f"peak_err_x {op} 2").violation(frame)
        assert violation[1] == 0.0 and np.isnan(violation[3])


@settings(deadline=None)
@given(
    values=st.lists(st.floats(-1e6, 1e6) | st.just(math.nan), min_size=1, max_size=20),
    op=st.sampled_from(OPERATORS),
    bound=st.floats(-1e6, 1e6),
)
def test_violation_against_numpy(values, op, bound):
    frame = one_column(values)
    constraint = Constraint("peak_err_x", op, bound)
    v = np.asarray(values, dtype=float)
    beyond = v - bound if op in ("<=", "<") else bound - v
    with np.errstate(invalid="ignore"):
        expected = np.where(np.isnan(v), np.nan, np.maximum(beyond, 0.0)) / max(abs(bound), 1e-12)
    violation = constraint.violation(frame).to_numpy()
    assert_allclose(violation, expected, rtol=1e-12, atol=0, equal_nan=True)
    assert (violation[~np.isnan(v)] >= 0).all()
    satisfied = constraint.satisfied(frame).to_numpy()
    assert not satisfied[np.isnan(v)].any()
    assert (violation[satisfied] == 0).all()  # within the bound: no violation
    if op in ("<=", ">="):
        assert_array_equal(violation[~np.isnan(v)] == 0, satisfied[~np.isnan(v)])


# --- parse_stats ---------------------------------------------------------------------------


def test_parse_stats_accepts_the_named_forms():
    assert parse_stats("mean,std,min,max,p05,p50,p95") == (
        "mean", "std", "min", "max", "p05", "p50", "p95",
    )  # fmt: skip
    assert parse_stats(" mean , p95 ") == ("mean", "p95")
    assert parse_stats(["p00", "p99"]) == ("p00", "p99")
    assert parse_stats("max,mean,max") == ("max", "mean")


@pytest.mark.parametrize(
    "text, bad",
    [
        ("median", "median"),
        ("mean,avg", "avg"),
        ("p5", "p5"),
        ("p100", "p100"),
        ("P50", "P50"),
        ("p50.5", "p50.5"),
        ("mean,,std", ""),
        ("Mean", "Mean"),
    ],
)
def test_parse_stats_names_an_unknown_stat_and_lists_the_forms(text, bad):
    with pytest.raises(SelectionError) as error:
        parse_stats(text)
    message = str(error.value)
    assert repr(bad) in message
    for form in ("mean", "std", "min", "max", "pNN", "p95"):
        assert form in message
    no_flags(error)


def test_parse_stats_refuses_nothing():
    with pytest.raises(SelectionError, match="none given"):
        parse_stats("")


# --- group_by and aggregate ----------------------------------------------------------------

STATS = ("mean", "std", "min", "max", "p05", "p50", "p95")


def numpy_stat(values: np.ndarray, stat: str) -> float:
    """The statistic by plain NumPy (NaN without values; std with ddof 1)."""
    if len(values) == 0 or (stat == "std" and len(values) < 2):
        return math.nan
    if stat.startswith("p"):
        return float(np.percentile(values, int(stat[1:]), method="linear"))
    if stat == "std":
        return float(np.std(values, ddof=1))
    return float({"mean": np.mean, "min": np.min, "max": np.max}[stat](values))


@st.composite
def sweeps(draw) -> pd.DataFrame:
    n = draw(st.integers(1, 40))
    metric = st.floats(-1e3, 1e3, allow_nan=False)
    frame = pd.DataFrame(
        {
            "case_id": np.arange(n),
            "damping_K": draw(st.lists(st.sampled_from([0.0, 0.9, 1.9]), min_size=n, max_size=n)),
            "payload_known": draw(st.lists(st.booleans(), min_size=n, max_size=n)),
            "status": draw(
                st.lists(st.sampled_from(["ok", "ok", "diverged", "error"]), min_size=n, max_size=n)
            ),
            "peak_err_x": draw(st.lists(metric, min_size=n, max_size=n)),
            "total_impulse": draw(st.lists(metric, min_size=n, max_size=n)),
        }
    )
    if draw(st.booleans()):  # as the runner writes them: every metric NaN when not ok
        frame.loc[frame["status"] != "ok", ["peak_err_x", "total_impulse"]] = np.nan
    return frame  # else junk values that must not count


BY = {  # by -> the columns it names
    ("damping.K",): ["damping_K"],
    ("damping_K", "payload.known"): ["damping_K", "payload_known"],
    (): [],
}


@settings(deadline=None, max_examples=60)
@given(frame=sweeps(), by=st.sampled_from(list(BY)))
def test_aggregate_equals_numpy_over_the_ok_rows_of_each_group(frame, by):
    table = aggregate(frame, list(by), ["peak_err_x", "total_impulse"], ",".join(STATS))
    keys = BY[by]
    if keys:
        groups = sorted({tuple(row) for row in frame[keys].itertuples(index=False)})
        assert [tuple(row) for row in table[keys].itertuples(index=False)] == groups  # sorted
    else:
        groups = [()]
    assert len(table) == len(groups)
    expected_columns = [*keys, "n_ok", "n_diverged"]
    expected_columns += [f"{m}_{s}" for m in ("peak_err_x", "total_impulse") for s in STATS]
    assert list(table.columns) == expected_columns
    for row, key in zip(table.itertuples(index=False), groups, strict=True):
        members = frame[(frame[keys] == pd.Series(key, index=keys)).all(axis=1)] if keys else frame
        ok = members[members["status"] == "ok"]
        assert row.n_ok == len(ok)
        assert row.n_diverged == int((members["status"] == "diverged").sum())
        for metric in ("peak_err_x", "total_impulse"):
            for stat in STATS:
                want = numpy_stat(ok[metric].to_numpy(float), stat)
                got = getattr(row, f"{metric}_{stat}")
                assert_allclose(got, want, rtol=1e-9, atol=1e-9, equal_nan=True,
                                err_msg=f"{metric}_{stat} of {key}")  # fmt: skip


def test_aggregate_of_the_cases_table_by_hand():
    frame = cases_frame()  # case 3 (K 0, Ts 0.01, known) diverged
    table = aggregate(frame, ["damping.K", "simulation.sampling_time"], ["peak_err_x"], "max")
    assert table[["damping_K", "simulation_sampling_time"]].values.tolist() == [
        [0.0, 0.005], [0.0, 0.01], [0.9, 0.005], [0.9, 0.01], [1.9, 0.005], [1.9, 0.01],
    ]  # fmt: skip
    assert table["n_ok"].tolist() == [2, 1, 2, 2, 2, 2]
    assert table["n_diverged"].tolist() == [0, 1, 0, 0, 0, 0]
    peak = frame["peak_err_x"].to_numpy()
    assert table.loc[1, "peak_err_x_max"] == peak[2]  # case 3 left out
    assert table.loc[5, "peak_err_x_max"] == peak[11]


def test_aggregate_groups_a_swept_vector_and_keeps_groups_without_ok_cases():
    frame = cases_frame().iloc[:4].copy()
    frame["disturbance_force"] = [[0.0, -10.0], [0.0, 0.0], [0.0, -10.0], [0.0, 0.0]]
    frame["status"] = ["ok", "diverged", "ok", "diverged"]
    table = aggregate(frame, ["disturbance_force"], ["correction_impulse"], ["mean"])
    assert table["disturbance_force"].tolist() == [(0.0, -10.0), (0.0, 0.0)]
    assert table["n_ok"].tolist() == [2, 0] and table["n_diverged"].tolist() == [0, 2]
    impulse = frame["correction_impulse"].to_numpy()
    assert table.loc[0, "correction_impulse_mean"] == pytest.approx((impulse[0] + impulse[2]) / 2)
    assert np.isnan(table.loc[1, "correction_impulse_mean"])


def test_aggregate_and_group_by_name_a_bad_column():
    frame = cases_frame()
    for call, role in [
        (lambda: aggregate(frame, ["nope"], ["peak_err_x"]), "by 'nope'"),
        (lambda: aggregate(frame, ["damping.K"], ["nope"]), "metric 'nope'"),
        (lambda: aggregate(frame, ["damping.K"], ["status"]), "metric 'status'"),
        (lambda: aggregate(frame, ["damping.K"], ["peak_err_x"], "median"), "stat 'median'"),
        (lambda: group_by(frame, ["damping.Q"]), "by 'damping.Q'"),
        (lambda: group_by(frame, []), "by"),
    ]:
        with pytest.raises(SelectionError, match=role) as error:
            call()
        no_flags(error)


def test_group_by_resolves_config_paths():
    frame = cases_frame()
    sizes = group_by(frame, ["damping.K", "payload.known"]).size()
    assert sizes.index.names == ["damping_K", "payload_known"]
    assert sizes.tolist() == [2] * 6
    frame["disturbance_force"] = [[0.0, -10.0] if i % 3 else [0.0, 0.0] for i in range(12)]
    sizes = group_by(frame, ["disturbance.force"]).size()  # a swept vector, as tuples
    assert sizes.to_dict() == {(0.0, -10.0): 8, (0.0, 0.0): 4}


# --- where ---------------------------------------------------------------------------------


def test_where_errors_are_in_the_librarys_words():
    frame = cases_frame()
    for where, says in [
        ("damping.K", "expected COL=VALUE"),
        ("damping.K=[0", "not valid YAML"),
        ("payload_known=1", "true/false"),
        ("damping.K=fast", "numeric"),
        ("damping.K=0.5", "values present: 0, 0.9, 1.9"),
    ]:
        with pytest.raises(SelectionError) as error:
            select(frame, [where])
        assert str(error.value).startswith(f"where {where!r}: ") and says in str(error.value)
        no_flags(error)
    assert parse_where("damping.K=[0, 1]") == ("damping.K", [0, 1])
    rows, pinned = select(frame, ["damping.K=0.9000000000001", "payload_known=true"])
    assert rows["case_id"].tolist() == [5, 7] and pinned == {"damping_K": 0.9000000000001,
                                                              "payload_known": True}  # fmt: skip
