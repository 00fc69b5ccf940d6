"""Tests of the frame braking manoeuvre (plant/frame/manoeuvre.py; thesis 5.3, Fig. 5.5).

The full 8 s runs take 10-40 s each and live in experiments/frame/braking_run.py; here
only the activation transient (1 s) and the measurement functions are checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ParameterError
from plant.frame.manoeuvre import (
    activation_schedules,
    braking_manoeuvre,
    lateral_shift,
    rest_state,
    summarise,
    vibration_envelope,
)
from plant.frame.model import frame_model
from plant.presets import preset
from plant.simulate import SimResult

P = preset("thesis-ch5-frame")


@pytest.fixture(scope="module")
def model():
    return frame_model("original", P)


@pytest.fixture(scope="module")
def activation_run(model):
    """Thesis protocol (Fig. 5.5): brake off, activated at 0.5 s; first second only."""
    return braking_manoeuvre(model, P, start="activation", t_end=1.0, y_rest_m=2e-4)


def test_schedules():
    u, f = activation_schedules(120.0, 3000.0, 0.5, 7.0, 0.01)
    assert u(0.49) == 0.0 and u(0.505) == pytest.approx(60.0) and u(1.0) == 120.0
    assert f(3.0) == 3000.0 and f(7.005) == pytest.approx(1500.0) and f(7.5) == 0.0
    with pytest.raises(ParameterError):
        activation_schedules(120.0, 3000.0, 0.5, 0.502, 0.01)  # off inside the ramp
    with pytest.raises(ParameterError):
        braking_manoeuvre(None, P, start="rolling")  # type: ignore[arg-type]


def test_rest_state_and_lateral_shift(model):
    """Brake off: no flux, only the weight of the brake on the rail (382 kg, plant/frame/NOTES.md),
    frame centred; the lateral shift moves every point by d in y only."""
    op = rest_state(model, P.replace(v=12.0))
    nq = model.info["n_q"]
    assert np.all(op.x[2 * nq:2 * nq + 8] == 0.0)
    assert op.outputs["F_N_total"] == pytest.approx(382.0 * P.g, rel=0.01)
    assert abs(op.outputs["y_A1"]) > 1e-5  # symmetric spread of the endpieces under F_B
    # left/right symmetric to round-off (an offset here would seed asym2)
    assert abs(op.outputs["y_A1"] + op.outputs["y_C1"]) < 1e-12
    # fluxes zeroed: the residual is what the 1e-6 magnetic forces at u_eps leave (~0.01 N)
    assert op.residual < 1e-5 * 382.0 * P.g
    q = lateral_shift(model, 1e-3)
    for name, T in model.info["maps"].items():
        np.testing.assert_allclose(T @ q, [0.0, 1e-3, 0.0], atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_activation_transient(activation_run, model):
    """Thesis 5.3: "with the activation of the brake, the brake forces F_B,A and F_B,C
    increase" from the weight-only friction to the braking level (ours at 43.2 km/h
    steady: 12.6 kN per stop; thesis Fig. 5.5(c), equivalent force ≈ 0.5 of F_B per side
    times 2)."""
    res, summ = activation_run
    t = res.t
    before, after = t < 0.5, t > 0.9
    assert np.all(res["u_src"][before] == 0.0) and np.all(res["u_src"][after] == P.u_src)
    assert np.all(res.params["F_cyl"][before] == 0.0)
    assert np.all(res.params["F_cyl"][after] == P.F_cyl)
    fb0 = res["F_B_A"][before]
    # brake off: friction of the weight only, mu(43 km/h) * (382 + 320 kg) g / 2 per stop
    assert np.max(fb0) < 500.0
    fb1 = res["F_B_A"][after]
    assert np.min(fb1) > 10e3  # ours 12.5 kN
    assert np.max(np.abs(res["phi_A1"][before])) < 1e-12
    y_mean = 0.5 * (res["y_A1"] + res["y_C1"])  # rigid lateral part (global y)
    # brake off: nothing centres the frame, the seeded offset stays (within 0.1 µm)
    assert np.max(np.abs(y_mean[before] - 2e-4)) < 1e-7
    # with the flux the magnetic centring pulls it in: lateral swing through zero, and the
    # asymmetric seed shows in the left/right brake-force difference
    win = (t > 0.5) & (t < 0.8)
    assert np.min(y_mean[win]) < 0.0 < 2e-4
    assert np.std((res["F_B_A"] - res["F_B_C"])[win]) > 10.0
    assert summ.losses_by_band[">30"] == {"A": 0, "C": 0}
    # the front inward endpieces open as soon as the flux has built up (steady states:
    # A2/C2 open below ~55 km/h, B2/D2 below ~15 km/h; Fig. 5.1), the rear ones not earlier
    assert summ.inward_open_t["A2"] == pytest.approx(1.0, abs=2e-3)
    assert np.isnan(summ.inward_open_t["B2"]) or \
        summ.inward_open_t["B2"] >= summ.inward_open_t["A2"]
    assert res.info["start"] == "activation"


def _fake(t, fa, fc, v):
    n = t.size
    cols = np.column_stack([fa, fc])
    return SimResult("fake", t, np.zeros((n, 0)), np.zeros((n, 0)), cols, (), (),
                     ("F_B_A", "F_B_C"), {}, {"v": v})


def test_envelope_and_onset_detection():
    """RMS of a sine on a trend is amp/sqrt(2); the onset is the first window above the
    threshold, losses are counted per band."""
    t = np.arange(0.0, 4.0, 1e-3)
    v = (40.0 - 10.0 * t) / 3.6  # km/h 40 -> 0 at 4 s
    amp = np.where(t < 2.0, 100.0, 4000.0)
    fa = 12e3 + 500 * t + amp * np.sin(2 * np.pi * 28 * t)
    _, rms = vibration_envelope(t, fa)
    assert rms[0] == pytest.approx(100 / np.sqrt(2), rel=0.02)
    assert rms[-1] == pytest.approx(4000 / np.sqrt(2), rel=0.02)
    fa2 = fa.copy()  # the stop opens once per cycle in 3.05-3.55 s
    fa2[(t >= 3.05) & (t < 3.55) & (np.sin(2 * np.pi * 28 * t) < -0.5)] = 0.0
    s = summarise(_fake(t, fa2, 24e3 - fa2, v), {"F_B_A": 12e3, "F_B_C": 12e3},
                  on_window=(0.5, np.inf))
    assert s.onset_t == pytest.approx(2.0)
    assert s.onset_kmh == pytest.approx(20.0, rel=1e-6)
    assert s.losses_by_band["<10"]["A"] == 14  # 0.5 s at 28 Hz
    assert s.losses_by_band[">30"]["A"] == 0
    assert s.lr_correlation == pytest.approx(-1.0, abs=1e-6)  # C mirrors A: asymmetric


@pytest.mark.slow
def test_cli_designs_braking(tmp_path):
    """``mtbctl designs --braking`` runs the activation protocol per design (JSON keys)."""
    import json

    from typer.testing import CliRunner

    from mtbctl.cli import app

    png = tmp_path / "d.png"
    r = CliRunner().invoke(app, ["designs", "--designs", "d2", "--speeds-kmh", "40",
                                 "--braking", "--t-end", "1.2", "--json", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    b = json.loads(r.output)["braking"]
    assert b["start"] == "activation" and b["t_on"] == 0.5 and b["y_rest_mm"] == 1.0
    s = b["designs"]["d2"]
    assert set(s) >= {"onset_t", "onset_kmh", "stop_contact_losses", "losses_by_band",
                      "fb_pp_kN", "envelope_max_N", "lr_correlation"}
    assert s["stop_contact_losses"] == {"A": 0, "C": 0}  # D2: no loss (thesis 6.2.3)
    assert (tmp_path / "d_braking.png").exists()
    bad = CliRunner().invoke(app, ["designs", "--braking", "--start", "rolling"])
    assert bad.exit_code != 0
