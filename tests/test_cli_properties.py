"""Property-based tests of parameter overrides and numeric options (hypothesis).

Whatever number or text a user passes, a command either succeeds with strict JSON that
holds no NaN, or stops with one clean error line and exit code 2 -- never a traceback.
The examples are kept few and the problems small, so this stays quick.
"""

from __future__ import annotations

import json
import math
import os

import pytest
import typer.main
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mtbctl.cli import app
from plant.params import CHOICE_FIELDS, FIELD_SPECS, BrakeParams

_COMMAND = typer.main.get_command(app)
_SETTINGS = settings(max_examples=15, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.sampled_from([0.0, -0.0, 1e-300, -1.0, 1e308, float("nan"), float("inf")]),
)
number_text = st.one_of(numbers.map(repr), st.sampled_from(["", "abc", "1e", "--1", "None",
                                                             "nan", "-inf", "1,5"]))


def _strict(text: str):
    def bad(c):
        raise AssertionError(f"non-strict JSON constant {c}")

    return json.loads(text, parse_constant=bad)


def _no_nan(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_no_nan(v) for v in obj)
    return True


def _invoke(args, tmp_path):
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        return CliRunner().invoke(_COMMAND, [str(a) for a in args])
    finally:
        os.chdir(here)


def _check(res, args):
    assert "Traceback" not in res.output, (args, res.output)
    assert res.exception is None or isinstance(res.exception, SystemExit), (args, res.exception)
    assert res.exit_code in (0, 2), (args, res.exit_code, res.output)
    if res.exit_code == 0:
        data = _strict(res.stdout)
        assert _no_nan(data), (args, "NaN or inf in the output")
    else:
        lines = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
        assert lines, (args, res.output)


numeric_fields = sorted(FIELD_SPECS)


@_SETTINGS
@given(name=st.sampled_from(numeric_fields), value=number_text)
def test_set_override_never_tracebacks(tmp_path, name, value):
    args = ["params", "--json", "--set", f"{name}={value}"]
    _check(_invoke(args, tmp_path), args)


@_SETTINGS
@given(name=st.sampled_from(sorted(CHOICE_FIELDS)), value=st.text(max_size=8))
def test_choice_override_never_tracebacks(tmp_path, name, value):
    args = ["params", "--json", "--set", f"{name}={value}"]
    _check(_invoke(args, tmp_path), args)


@_SETTINGS
@given(overrides=st.dictionaries(st.sampled_from(["C_rot", "k_mu", "a", "mu_G", "D",
                                                  "u_src", "v"]),
                                 st.floats(min_value=-2.0, max_value=5.0), max_size=3))
def test_eig_on_overridden_parameters_is_finite_or_refused(tmp_path, overrides):
    args = ["eig", "--json", *[x for k, v in overrides.items() for x in ("--set", f"{k}={v}")]]
    _check(_invoke(args, tmp_path), args)


@_SETTINGS
@given(speed=numbers)
def test_speed_option_never_tracebacks(tmp_path, speed):
    args = ["params", "--json", "--speed-kmh", repr(speed)]
    res = _invoke(args, tmp_path)
    _check(res, args)
    if res.exit_code == 0:
        assert math.isclose(_strict(res.stdout)["params"]["v"], speed / 3.6, rel_tol=1e-12)


@_SETTINGS
@given(lo=numbers, hi=numbers, nx=st.integers(-2, 4), ny=st.integers(-2, 4))
def test_map_options_never_traceback(tmp_path, lo, hi, nx, ny):
    args = ["map", "--json", "--x", "C_rot", "--x-range", repr(lo), repr(hi),
            "--nx", nx, "--ny", ny]
    _check(_invoke(args, tmp_path), args)


@_SETTINGS
@given(t_end=numbers, dt_out=numbers, step_time=numbers, rtol=numbers)
def test_simulate_options_are_refused_before_work(tmp_path, t_end, dt_out, step_time, rtol):
    """Only bad combinations are drawn: every one must be refused with exit 2."""
    ok = (math.isfinite(t_end) and t_end > 0 and math.isfinite(dt_out) and dt_out > 0
          and math.isfinite(step_time) and 0 <= step_time < t_end
          and math.isfinite(rtol) and 0 < rtol <= 0.1)
    if ok:
        t_end = -abs(t_end)  # make it bad: this test must never start a simulation
    args = ["simulate", "--json", "--t-end", repr(t_end), "--dt-out", repr(dt_out),
            "--step-time", repr(step_time), "--rtol", repr(rtol)]
    res = _invoke(args, tmp_path)
    _check(res, args)
    assert res.exit_code == 2


def test_defaults_are_valid_parameters():
    assert BrakeParams().with_overrides(()) == BrakeParams()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e400"])
def test_nonfinite_overrides_name_the_field(tmp_path, value):
    res = _invoke(["params", "--set", f"C_rot={value}"], tmp_path)
    assert res.exit_code == 2 and "C_rot" in res.output and "Traceback" not in res.output
