"""The paper's simulations (Section VI) as reproduced, and what does not.

Default (fast) tests: the geodesic error map and the interpolation used for
the attraction fractions, the spherical pendulum, and the examples and the
``reproduce`` command in fast mode. The long reproduction runs are marked
``slow`` (each 20–60 s here; CI runs them, see docs/reproduction.rst).
"""

import json
import os
import runpy
from pathlib import Path

import numpy as np
import pytest

from ltvgeo import simulate
from ltvgeo.__main__ import main as cli_main
from ltvgeo.demos import (
    GeodesicFeedback,
    attraction_fraction,
    geodesic_error,
    interpolate_state,
    paper_case,
    reproduce_fig3,
    reproduce_quadload,
)
from ltvgeo.geometry import so3_exp
from ltvgeo.linearize import variation_linearize
from ltvgeo.lqr import finite_horizon_lqr

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _lqr(case):
    return finite_horizon_lqr(variation_linearize(case.plant, case.reference),
                              case.Q, case.R, case.Qf)


# --------------------------------------------------------------------------
# geodesic error map and interpolation (fast)
# --------------------------------------------------------------------------
def test_geodesic_error_inverts_retract(rng):
    space = paper_case("quadload", horizon=1.0).plant.space
    ref = paper_case("quadload", horizon=1.0).reference
    xd = ref.state(0.3)
    # configuration errors up to 3 rad (beyond 90°, where the sine maps fold)
    s = rng.normal(size=(50, 18))
    for sl in (slice(6, 9), slice(12, 15)):
        d = s[:, sl]
        d *= (rng.uniform(0, 3.0, 50) / np.linalg.norm(d, axis=1))[:, None]
    q_d = xd[6:9]
    s[:, 6:9] -= (s[:, 6:9] @ q_d)[:, None] * q_d  # ξ ⊥ q_d (the constraint)
    x = space.retract(np.broadcast_to(xd, (50, 24)), s)
    w_d = xd[9:12]
    # retract keeps ω tangent to q; compare the tangent part of δω
    got = geodesic_error(space, x, xd)
    np.testing.assert_allclose(got[:, :9], s[:, :9], atol=1e-10)  # round-off
    np.testing.assert_allclose(got[:, 12:], s[:, 12:], atol=1e-10)
    q = x[:, 6:9]
    dw_t = s[:, 9:12] + w_d - np.sum((s[:, 9:12] + w_d) * q, 1)[:, None] * q - w_d
    np.testing.assert_allclose(got[:, 9:12], dw_t, atol=1e-10)


def test_geodesic_error_agrees_with_consistent_to_first_order(rng):
    space = paper_case("pendulum3d", horizon=1.0).plant.space
    xd = np.r_[so3_exp([0.2, -0.4, 1.0]).ravel(), 0.3, -0.1, 1.5]
    s = rng.normal(size=6)
    diffs = []
    for eps in (1e-2, 1e-3):
        x = space.retract(xd, eps * s)
        diffs.append(np.linalg.norm(geodesic_error(space, x, xd)[0]
                                    - space.error(x, xd)))
    # agreement to first order: the difference is O(ε²) or smaller, i.e.
    # drops at least ~100x per 10x smaller step (on SO(3) it is ε³/6: e_R =
    # sin θ a against θ a, measured ratio 1000)
    assert diffs[0] / diffs[1] > 80


def test_interpolate_state_endpoints():
    case = paper_case("quadload", horizon=1.0)
    xd0 = case.reference.state(0.0)
    for x0 in case.initial_states.values():
        X = interpolate_state(case.plant.space, xd0, x0, [0.0, 0.5, 1.0])
        np.testing.assert_allclose(X[0], xd0, atol=1e-12)
        np.testing.assert_allclose(X[2], x0, atol=1e-9)  # 180° log: round-off
        s = geodesic_error(case.plant.space, X[1], xd0)[0]
        s0 = geodesic_error(case.plant.space, x0, xd0)[0]
        np.testing.assert_allclose(s[[0, 1, 2, 12, 13, 14]],
                                   0.5 * s0[[0, 1, 2, 12, 13, 14]], atol=1e-9)
    with pytest.raises(ValueError, match="alpha"):
        interpolate_state(case.plant.space, xd0, x0, np.ones((2, 2)))


def test_geodesic_feedback_matches_gain_law_for_small_errors():
    # near the reference the geodesic and consistent maps agree to first
    # order, so the two closed loops agree to second order in the error
    case = paper_case("spherical", horizon=2.0)
    lqr = _lqr(case)
    ref = case.reference.resample(case.plant, dt=0.01)
    x0 = interpolate_state(case.plant.space, ref.state(0.0),
                           case.initial_states["paper"], [0.01])
    r1 = simulate(case.plant, lqr, x0, reference=ref, dt=2e-3)
    r2 = simulate(case.plant, GeodesicFeedback(case.plant, lqr, ref, dt=2e-3), x0,
                  reference=ref, dt=2e-3, vectorized=True)
    e0 = np.abs(r1.s[:, 0, 0]).max()
    assert np.abs(r1.s - r2.s).max() < 0.05 * e0


# --------------------------------------------------------------------------
# Done-when items
# --------------------------------------------------------------------------
def test_spherical_pendulum_converges():
    # Section VI-B from q0 = [-√2/2, 0, -√2/2], ω0 = [0, 1.5, 0]: the paper's
    # Fig. 4 settles in about 1 s; measured Ψ_q < 1e-3 from t = 0.85 s on.
    case = paper_case("spherical", horizon=4.0)
    lqr = _lqr(case)
    ref = case.reference.resample(case.plant, dt=0.01)
    for conv in ("consistent", "paper"):
        r = simulate(case.plant, lqr, case.initial_states["paper"], reference=ref,
                     dt=2e-3, convention=conv)
        assert not r.diverged
        assert r.settling_time("psi_q", 1e-3) < 2.0
        # measured 2.4e-4 at T = 4 s (the small terminal weight P_T = I lets
        # the error decay slower near the end of the horizon)
        assert r.final_errors()["e_q"] < 1e-3


@pytest.mark.slow
def test_pendulum3d_recovers_from_psi_2():
    # Done when: Ψ_R ≤ 1e-3 from Ψ_R(0) = 2 (the maximum attitude error).
    # Needs T ≈ 20 s: measured Ψ_R(20) = 6e-10 (consistent) and 3e-9 (paper),
    # below 1e-3 from t ≈ 10.3 s; with the paper's T = 10 s, Ψ_R(10) =
    # 2.3e-3 (consistent) and 2.7e-3 (paper), still above 1e-3.
    res = reproduce_fig3(None, fast=False, horizons=(10.0, 20.0))
    rows = {(r["horizon"], r["error_map"]): r for r in res["rows"]}
    for em in ("consistent", "paper"):
        assert rows[(10.0, em)]["initial"] == pytest.approx(2.0, abs=1e-12)
        assert 1e-3 < rows[(10.0, em)]["final"] < 5e-3
        assert rows[(20.0, em)]["final"] <= 1e-3
        assert rows[(20.0, em)]["settling_time"] < 15.0


@pytest.fixture(scope="module")
def quad_nominal():
    case = paper_case("quadload", horizon=10.0)
    lqr = _lqr(case)
    ref = case.reference.resample(case.plant, dt=0.01)
    return case, lqr, ref


@pytest.mark.slow
def test_quadload_trial1_converges(quad_nominal):
    # Done when: trial 1 (quadrotor inverted) converges to ‖e_x‖ ≤ 1 cm.
    # Measured ‖e_x(10)‖ = 1.0e-3 (consistent), 1.7e-3 (paper).
    case, lqr, ref = quad_nominal
    for conv in ("consistent", "paper"):
        r = simulate(case.plant, lqr, case.initial_states["trial1"], reference=ref,
                     dt=2e-3, convention=conv)
        assert not r.diverged
        assert r.final_errors()["e_x"] <= 0.01
        assert r.final_errors()["psi_R"] <= 1e-6  # measured 2e-9, 1e-8


@pytest.mark.slow
def test_quadload_trials_2_3_as_documented(quad_nominal):
    # Not a reproduction of the paper: the documented behaviour with the
    # default parameters (docs/reproduction.rst). Trials 2 and 3 leave the
    # reference (‖e_x(10)‖ > 100 m) under both error maps; trial 3 with q0's
    # z mirrored converges; trial 2 is at the edge of the region of
    # attraction (α* = 0.95), trial 3 far outside (α* = 0.55).
    case, lqr, ref = quad_nominal
    trials = dict(case.initial_states)
    x3m = trials["trial3"].copy()
    x3m[8] *= -1
    X0 = np.stack([trials["trial2"], trials["trial3"], x3m])
    for conv in ("consistent", "paper"):
        r = simulate(case.plant, lqr, X0, reference=ref, dt=2e-3, convention=conv,
                     max_error=1e3, save_every=50)
        ex = r.final_errors()["e_x"]
        assert ex[0] > 10 and ex[1] > 10 and ex[2] < 0.01
    a2 = attraction_fraction(case, lqr, trials["trial2"], reference=ref)
    a3 = attraction_fraction(case, lqr, trials["trial3"], reference=ref)
    assert a2["alpha_star"] == pytest.approx(0.95)
    assert a3["alpha_star"] == pytest.approx(0.55)


@pytest.mark.slow
def test_quadload_geodesic_map_and_heavier_load():
    # The two changes under which more trials converge (docs): the geodesic
    # error map recovers trial 2 (‖e_x(10)‖ = 1.4e-2 m, still decaying), not
    # trial 3; with m_L = 0.5 kg all three trials converge under every map.
    res = reproduce_quadload(None, fast=False, attraction=False)
    rows = {(r["params"], r["error_map"], r["trial"]): r for r in res["rows"]}
    assert rows[("default", "geodesic", "trial2")]["final"] < 0.05
    assert rows[("default", "geodesic", "trial3")]["final"] > 10
    for em in ("consistent", "paper", "geodesic"):
        for tr in ("trial1", "trial2", "trial3"):
            assert rows[('{"mL": 0.5}', em, tr)]["final"] <= 0.01


# --------------------------------------------------------------------------
# examples and command line in fast mode
# --------------------------------------------------------------------------
def test_reproduce_cli_fast(tmp_path, capsys):
    assert cli_main(["reproduce", "--out", str(tmp_path), "--fast"]) == 0
    summary = json.loads((tmp_path / "reproduce.json").read_text())
    assert summary["fast"] is True
    figs = {r["figure"] for r in summary["rows"]}
    assert figs == {"3", "4", "5-6", "7"}
    maps = {r["error_map"] for r in summary["rows"]}
    assert {"consistent", "paper"} <= maps
    for name in summary["files"]:
        path = tmp_path / name
        assert path.suffix == ".png" and 0 < path.stat().st_size < 200_000
    assert {"fig3_T3.png", "fig4_sphere.png", "fig5.png", "fig7.png"} <= set(
        summary["files"])
    out = capsys.readouterr().out
    assert "settles" in out and "spherical" in out
    # the spherical pendulum converges even on the short horizon
    sph = [r for r in summary["rows"] if r["system"] == "spherical"]
    assert all(r["status"] == "converged" for r in sph)


def test_examples_run_fast(monkeypatch, capsys):
    monkeypatch.setenv("LTVGEO_FAST", "1")
    ns = runpy.run_path(str(EXAMPLES / "reproduce_paper.py"), run_name="example")
    res = ns["fig4"]()
    assert all(r["status"] == "converged" for r in res["rows"])
    ns = runpy.run_path(str(EXAMPLES / "investigate_quadload.py"), run_name="example")
    rows = ns["main"]()
    assert {r["variant"] for r in rows} == {"consistent", "geodesic"}
    assert "trial3_mirrored" in capsys.readouterr().out
    assert os.environ["LTVGEO_FAST"] == "1"
