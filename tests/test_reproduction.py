"""The paper's simulations (Section VI) as reproduced, its errata, and what
does not reproduce.

Default (fast) tier: the geodesic error map in closed loop, the errata
items the reproduction page adds (constraint rows of eq. (3), Proposition
1's [B 𝒜B]), Fig. 4 with both readings of the tension, and the table's
outcome words. The long
reproduction runs are marked ``slow`` (each 10–60 s here; CI runs them,
see docs/reproduction.rst).
"""

import json
import os
import runpy
from pathlib import Path

import numpy as np
import pytest

from ltvgeo import simulate
from ltvgeo.__main__ import main as cli_main
from ltvgeo.controllability import ltv_ctrb
from ltvgeo.geometry import hat, psi_s2, so3_exp
from ltvgeo.linearize import variation_linearize
from ltvgeo.paper import (
    attraction_fraction,
    format_reproduction,
    paper_case,
    reproduce_fig3,
    reproduce_fig4,
    reproduce_quadload,
    run_demo,
)
from ltvgeo.systems import Pendulum3D, SphericalPendulum

from ._jet_refs import pendulum3d_reference, spherical_reference

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EPS = np.finfo(float).eps


# --------------------------------------------------------------------------
# the geodesic error map in closed loop (fast; the map itself: test_spaces.py)
# --------------------------------------------------------------------------
def test_geodesic_feedback_matches_gain_law_for_small_errors():
    # near the reference the geodesic and consistent maps agree to first
    # order, so the two closed loops agree to second order in the error
    case = paper_case("spherical", horizon=1.0)
    ref, lqr = case.design()
    x0 = case.plant.space.interpolate(ref.state(0.0), case.initial_states["fig4"],
                                      [0.01])
    r1 = simulate(case.plant, lqr, x0, reference=ref, dt=2e-3)
    r2 = simulate(case.plant, lqr, x0, reference=ref, dt=2e-3, convention="geodesic")
    e0 = np.abs(r1.s[:, 0, 0]).max()
    # both responses report s in their own map: compare the states' errors in
    # one map (the consistent one), second order in the 1 % initial error
    s2 = case.plant.space.error(np.moveaxis(r2.states, 0, -1),
                                np.moveaxis(r2.x_d, 0, -1)[None])
    assert np.abs(r1.s - np.moveaxis(s2, -1, 0)).max() < 0.05 * e0


# --------------------------------------------------------------------------
# errata items added with the reproduction page (fast)
# --------------------------------------------------------------------------
def test_constraint_second_row_is_the_variation_of_omega_dot_q(rng):
    # errata 11: C's second row is δ(ω·q) = 0 (eq. (3)); d/dt(q_d·ξ) = 0 is
    # no source for it: along the model's own A it vanishes for every s
    plant = SphericalPendulum()
    ref = spherical_reference(plant, rng, speed=1.3)
    ltv = variation_linearize(plant, ref, "analytic")
    for t in (0.3, 1.1):
        xd = ref.state(t)
        qd, wd = xd[:3], xd[3:]
        C = plant.space.constraint(xd)
        s = rng.normal(size=(20, 6))
        # (a) δ(ω·q) at x(ε) = (exp(εξ̂) q_d, ω_d + ε δω), central differences:
        # truncation ε²·O(|s|²) ≈ 1e-10, round-off ~eps/ε ≈ 1e-11
        h = 1e-5
        dwq = [((wd + h * si[3:]) @ so3_exp(h * si[:3]) @ qd
                - (wd - h * si[3:]) @ so3_exp(-h * si[:3]) @ qd) / (2 * h) for si in s]
        np.testing.assert_allclose(dwq, s @ C[1], atol=1e-8)
        np.testing.assert_allclose(s @ C[0], s[:, :3] @ qd, atol=10 * EPS)
        # (b) d/dt(q_d·ξ) = (C₁A + Ċ₁)s = 0 for every s, with ltvgeo's
        # A₁₁ = ω̂_d and with the printed q_d q_dᵀ ω̂_d (same first row of CA)
        A, _, Cs = ltv.taylor(t, 1)
        A0, C0, C1 = A[0], Cs[0], Cs[1]
        row = C0[0] @ A0 + C1[0]
        assert np.abs(row).max() <= 100 * EPS * np.abs(A0).max()
        A_printed = A0.copy()
        A_printed[:3, :3] = np.outer(qd, qd) @ hat(wd)
        assert np.abs(C0[0] @ A_printed + C1[0]).max() <= 100 * EPS * np.abs(A0).max()
        # (c) Lemma 1's printed value q̇_dᵀξ − q_dᵀδω of that derivative is
        # not zero off the second constraint (δω ∥ q_d breaks only row 2)
        s_bad = np.r_[0, 0, 0, qd]
        assert abs(s_bad @ C[1]) == pytest.approx(1.0, abs=10 * EPS)
        assert abs(np.cross(wd, qd) @ s_bad[:3] - qd @ s_bad[3:]) > 0.5
        assert abs(row @ s_bad) <= 100 * EPS * np.abs(A0).max()


def test_proposition1_corrected_B_AB(rng):
    # errata 12: with B = [0; J⁻¹] (errata 3) and M₁ = Ḃ − AB (errata 7),
    # [B M₁] = [[0, −J⁻¹], [J⁻¹, −A₂₂J⁻¹]], A₂₂ = J⁻¹((JΩ_d)^ − Ω̂_dJ);
    # the printed [[0, I], [I, J⁻¹(JΩ̂_d − Ω̂_dJ)]] differs unless J = I;
    # both have rank 6
    J = np.array([[0.12, 0.01, -0.02], [0.01, 0.09, 0.0], [-0.02, 0.0, 0.05]])
    plant = Pendulum3D(J=J)
    ref = pendulum3d_reference(plant, rng, speed=1.7)
    ltv = variation_linearize(plant, ref, "analytic")
    Ji = np.linalg.inv(J)
    Z, I3 = np.zeros((3, 3)), np.eye(3)
    for t in (0.2, 0.9):
        W = ref.state(t)[9:]
        A22 = Ji @ (hat(J @ W) - hat(W) @ J)
        want = np.block([[Z, -Ji], [Ji, -A22 @ Ji]])
        M = ltv_ctrb(ltv, t, order=1, stop=False)
        np.testing.assert_allclose(M, want, atol=1e-12 * np.abs(want).max())
        printed = np.block([[Z, I3], [I3, Ji @ (J @ hat(W) - hat(W) @ J)]])
        assert np.abs(M - printed).max() > 1.0
        assert np.linalg.matrix_rank(M) == np.linalg.matrix_rank(printed) == 6


def test_fig4_tension_sign_sets_the_initial_error():
    # ltvgeo's reading of T_d (the cable's force on the mass) starts 15°
    # off (Ψ_q(0) = 0.034); the opposite sign 165° off (1.97), the paper's
    # "very large initial error"
    psi = {}
    for sign in (1, -1):
        case = paper_case("spherical", horizon=1.0, tension_sign=sign)
        psi[sign] = float(psi_s2(case.initial_states["fig4"][:3],
                                 case.reference.state(0.0)[:3]))
    c30 = np.cos(np.pi / 6)
    # q₀ · q_d(0) = ±(√2/2)(cos 30° + sin 30°)
    assert psi[1] == pytest.approx(1 - np.sqrt(0.5) * (c30 + 0.5), abs=1e-14)
    assert psi[-1] == pytest.approx(1 + np.sqrt(0.5) * (c30 + 0.5), abs=1e-14)
    assert round(psi[1], 3) == 0.034 and round(psi[-1], 2) == 1.97
    with pytest.raises(ValueError, match="spherical"):
        paper_case("quadload", tension_sign=-1)


def test_fig4_both_signs_converge_and_table_words():
    # Section VI-B on a 3 s horizon (coarse step): both readings of the
    # tension converge; measured Ψ_q(3) = 3.5e-8 and 2.3e-5, settling
    # (Ψ_q ≤ 1e-3) at 0.85 s and 2.15 s (the printed error map: slow tier)
    res = reproduce_fig4(None, fast=True, maps=("consistent",))
    rows = {(r["variant"], r["convention"]): r for r in res["rows"]}
    assert len(rows) == 2
    for (variant, em), r in rows.items():
        assert r["outcome"] == "converged", (variant, em)
        assert r["final"] <= 1e-3 and r["settling_time"] < 3.0
        resp = res["responses"][(variant, em)]
        assert r["outcome"] == resp.outcome()[0]  # the library's word
    table = format_reproduction(res)
    assert table.count(" converged") >= 2 and "opposite sign" in table
    assert "not converged" not in table


# --------------------------------------------------------------------------
# Done-when items (slow)
# --------------------------------------------------------------------------
def test_attraction_fraction_reports_its_grid():
    # A short (0.5 s) run of the interface: one round of region_of_attraction
    # on the α grid, in the linear regime the final error scales with α
    # (measured ratio 2.00 for α = 0.1 and 0.2); nothing converges in 0.5 s.
    case = paper_case("quadload", horizon=0.5)
    ref, lqr = case.design()
    res = attraction_fraction(case, lqr, case.initial_states["trial2"],
                              reference=ref, alphas=[0.2, 0.1], dt=2e-3)
    assert res["alphas"] == [0.1, 0.2] and res["converged"] == [False, False]
    assert res["alpha_star"] == 0.0
    ex = res["final_e_x"]
    assert np.all(np.isfinite(ex)) and ex[1] / ex[0] == pytest.approx(2.0, rel=0.05)


@pytest.mark.slow
def test_demo_quadload_converges_on_all_three_trials(tmp_path):
    # issue 19: the first run of `python -m ltvgeo demo quadload` (params
    # "lab", m_L = 0.5 kg) converges on every Table I trial. Measured
    # ‖e_x(10)‖ = 8.03e-4, 2.90e-4, 5.02e-3 m (dt = 2 ms)
    summary = run_demo("quadload", tmp_path, figures=False, verbose=False)
    finals = {n: t["e_x_final"] for n, t in summary["trials"].items()}
    assert {t["outcome"] for t in summary["trials"].values()} == {"converged"}
    np.testing.assert_allclose(list(finals.values()), [8.03e-4, 2.90e-4, 5.02e-3],
                               rtol=0.02)
    saved = json.loads((tmp_path / "quadload" / "summary.json").read_text())
    assert saved["trials"] == json.loads(json.dumps(summary["trials"]))


@pytest.mark.slow
def test_pendulum3d_recovers_from_psi_2():
    # Done when: Ψ_R ≤ 1e-3 from Ψ_R(0) = 2 (the maximum attitude error).
    # Needs T ≈ 20 s: measured Ψ_R(20) = 6e-10 (consistent) and 3e-9 (paper),
    # below 1e-3 from t ≈ 10.3 s; with the paper's T = 10 s, Ψ_R(10) =
    # 2.3e-3 (consistent) and 2.7e-3 (paper), still above 1e-3.
    res = reproduce_fig3(None, fast=False, horizons=(10.0, 20.0))
    rows = {(r["horizon"], r["convention"]): r for r in res["rows"]}
    for em in ("consistent", "paper"):
        assert rows[(10.0, em)]["initial"] == pytest.approx(2.0, abs=1e-12)
        assert 1e-3 < rows[(10.0, em)]["final"] < 5e-3
        assert rows[(10.0, em)]["outcome"] == "not converged"
        assert rows[(20.0, em)]["final"] <= 1e-3
        assert rows[(20.0, em)]["outcome"] == "converged"
        assert rows[(20.0, em)]["settling_time"] < 15.0


@pytest.fixture(scope="module")
def quad_printed():
    case = paper_case("quadload", params="printed", horizon=10.0)
    ref, lqr = case.design()
    return case, lqr, ref


@pytest.mark.slow
def test_quadload_trial1_converges(quad_printed):
    # Done when: trial 1 (quadrotor inverted) converges to ‖e_x‖ ≤ 1 cm, with
    # either parameter set (here the printed one, m_L = 0.087 kg).
    # Measured ‖e_x(10)‖ = 1.0e-3 (consistent), 1.7e-3 (paper).
    case, lqr, ref = quad_printed
    for conv in ("consistent", "paper"):
        r = simulate(case.plant, lqr, case.initial_states["trial1"], reference=ref,
                     dt=2e-3, convention=conv)
        assert r.outcome() == "converged"
        assert r.final_errors()["e_x"] <= 0.01
        assert r.final_errors()["psi_R"] <= 1e-6  # measured 2e-9, 1e-8


@pytest.mark.slow
def test_quadload_trials_2_3_with_the_printed_parameters(quad_printed):
    # Not a reproduction of the paper: the documented behaviour with the
    # printed set (m_L = 0.087 kg, docs/reproduction.rst). Trials 2 and 3
    # leave the reference (‖e_x(10)‖ > 100 m, "not converged") under both
    # error maps; trial 3 with q0's z mirrored converges; trial 2 is at the
    # edge of the region of attraction (α* = 0.95), trial 3 far outside
    # (α* = 0.55).
    case, lqr, ref = quad_printed
    trials = dict(case.initial_states)
    x3m = trials["trial3"].copy()
    x3m[8] *= -1
    X0 = np.stack([trials["trial2"], trials["trial3"], x3m])
    for conv in ("consistent", "paper"):
        r = simulate(case.plant, lqr, X0, reference=ref, dt=2e-3, convention=conv,
                     max_error=1e3, save_every=50)
        ex = r.final_errors()["e_x"]
        assert ex[0] > 10 and ex[1] > 10 and ex[2] < 0.01
        assert list(r.outcome()) == ["not converged", "not converged", "converged"]
    a2 = attraction_fraction(case, lqr, trials["trial2"], reference=ref)
    a3 = attraction_fraction(case, lqr, trials["trial3"], reference=ref)
    assert a2["alpha_star"] == pytest.approx(0.95)
    assert a3["alpha_star"] == pytest.approx(0.55)


@pytest.mark.slow
def test_quadload_lab_parameters_and_geodesic_map():
    # With the lab's m_L = 0.5 kg all three trials converge under every
    # error map; with the printed set the geodesic map recovers trial 2
    # (‖e_x(10)‖ = 1.4e-2 m, still decaying: "not converged" at T), not
    # trial 3.
    res = reproduce_quadload(None, fast=False, attraction=False)
    rows = {(r["params"], r["convention"], r["trial"]): r for r in res["rows"]}
    for em in ("consistent", "paper", "geodesic"):
        for tr in ("trial1", "trial2", "trial3"):
            assert rows[("lab", em, tr)]["outcome"] == "converged", (em, tr)
            assert rows[("lab", em, tr)]["final"] <= 0.01
    assert rows[("printed", "geodesic", "trial2")]["final"] < 0.05
    assert rows[("printed", "geodesic", "trial3")]["final"] > 10


# --------------------------------------------------------------------------
# examples and command line in fast mode (slow: a minute together)
# --------------------------------------------------------------------------
@pytest.mark.slow
def test_reproduce_cli_fast(tmp_path, capsys):
    assert cli_main(["reproduce", "--out", str(tmp_path), "--fast"]) == 0
    summary = json.loads((tmp_path / "reproduce.json").read_text())
    assert summary["fast"] is True
    assert {r["figure"] for r in summary["rows"]} == {"3", "4", "5-6", "7"}
    assert {r["convention"] for r in summary["rows"]} >= {"consistent", "paper"}
    assert {r["outcome"] for r in summary["rows"]} <= {
        "converged", "not converged", "diverged"}
    for name in summary["files"]:
        path = tmp_path / name
        assert path.suffix == ".png" and 0 < path.stat().st_size < 300_000
    assert {"fig3_T3.png", "fig4_sphere.png", "fig5.png", "fig6_lab.png",
            "fig7_lab.png"} <= set(summary["files"])
    out = capsys.readouterr().out
    assert "settles" in out and "spherical" in out
    assert f"wrote {tmp_path / 'fig5.png'}" in out
    # the spherical pendulum converges even on the short horizon
    sph = [r for r in summary["rows"] if r["system"] == "spherical"]
    assert all(r["outcome"] == "converged" for r in sph)


@pytest.mark.slow
def test_examples_run_fast(monkeypatch, capsys):
    monkeypatch.setenv("LTVGEO_FAST", "1")
    ns = runpy.run_path(str(EXAMPLES / "reproduce_paper.py"), run_name="example")
    res = ns["fig4"]()
    assert all(r["outcome"] == "converged" for r in res["rows"])
    ns = runpy.run_path(str(EXAMPLES / "investigate_quadload.py"), run_name="example")
    rows = ns["main"]()
    assert {r["variant"] for r in rows} == {"consistent", "geodesic"}
    assert "trial3_mirrored" in capsys.readouterr().out
    assert os.environ["LTVGEO_FAST"] == "1"
