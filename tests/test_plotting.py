"""Smoke and data tests of ltvgeo.plotting (matplotlib Agg, no display)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ltvgeo.plotting import plot_errors, plot_overlay, plot_path_3d, plot_sphere  # noqa: E402
from ltvgeo.simulate import simulate  # noqa: E402

from .test_simulate import (  # noqa: E402
    K_BODY,
    FnReference,
    GainController,
    body_reference,
    body_x0,
    rigid_body,
    toy_ctrl,
    toy_plant,
    toy_x0,
)


@pytest.fixture(scope="module")
def body_resp():
    ref = body_reference(T=2.0)
    return simulate(rigid_body(), GainController(K_BODY, ref), body_x0(), dt=0.02)


@pytest.fixture(scope="module")
def toy_resp():
    xd0 = toy_x0(7)
    # a moving reference for the Euclidean part, so the path is a curve
    def state(t):
        x = np.broadcast_to(xd0, np.shape(t) + (24,)).copy()
        x[..., 0] = np.sin(t)
        x[..., 3] = np.cos(t)
        return x

    ref = FnReference(state, lambda t: np.zeros(np.shape(t) + (9,)), (0.0, 1.0))
    return simulate(toy_plant(), toy_ctrl, toy_x0(1), reference=ref, dt=0.02)


@pytest.fixture(scope="module")
def toy_batch(toy_resp):
    X0 = np.stack([toy_x0(1), toy_x0(2)])
    return simulate(toy_plant(), toy_ctrl, X0, reference=toy_resp.reference.source,
                    dt=0.02)


def test_plot_errors_lines_hold_metric_data(body_resp):
    fig = plot_errors(body_resp)
    assert isinstance(fig, Figure)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 3  # e_R, e_Omega, psi_R
    eR_lines = axes[0].get_lines()
    assert len(eR_lines) == 3
    for i, line in enumerate(eR_lines):
        np.testing.assert_array_equal(line.get_xdata(), body_resp.time)
        np.testing.assert_array_equal(line.get_ydata(), body_resp.metrics["e_R"][i])
    np.testing.assert_array_equal(axes[2].get_lines()[0].get_ydata(),
                                  body_resp.metrics["psi_R"])
    assert "Psi" in axes[2].get_ylabel()


def test_plot_errors_subset_logy_and_method(body_resp):
    fig = plot_errors(body_resp, metrics=["psi_R"], logy=True)
    ax = [a for a in fig.axes if a.get_visible()]
    assert len(ax) == 1 and ax[0].get_yscale() == "log"
    assert isinstance(body_resp.plot(), Figure)
    with pytest.raises(ValueError, match="unknown metric"):
        plot_errors(body_resp, metrics=["e_q"])


def test_plot_errors_product_space_and_batch(toy_resp, toy_batch):
    fig = plot_errors(toy_resp)
    assert len([a for a in fig.axes if a.get_visible()]) == 8
    fig = plot_errors(toy_batch, metrics=["e_q", "psi_q"])
    axes = [a for a in fig.axes if a.get_visible()]
    assert len(axes[0].get_lines()) == 3 * 2  # 3 components x 2 members
    assert len(axes[1].get_lines()) == 2
    np.testing.assert_array_equal(axes[1].get_lines()[1].get_ydata(),
                                  toy_batch.metrics["psi_q"][1])


def test_plot_sphere(toy_resp, toy_batch):
    fig = plot_sphere(toy_resp)
    ax = fig.axes[0]
    assert ax.name == "3d"
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "desired" in labels and "actual" in labels
    actual = ax.get_lines()[labels.index("actual")]
    x, y, z = actual.get_data_3d()
    np.testing.assert_allclose(x**2 + y**2 + z**2, 1.0, atol=1e-12)
    np.testing.assert_array_equal(x, toy_resp.states[6])
    fig = plot_sphere(toy_batch)
    assert len(fig.axes[0].get_lines()) == 3  # two members + desired
    with pytest.raises(ValueError, match="so3"):
        plot_sphere(toy_resp, component="R")


def test_plot_path_3d(toy_resp, toy_batch):
    fig = plot_path_3d([toy_resp, toy_batch], labels=["single", "batch"])
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines][:2] == ["desired", "single"]
    assert len(lines) == 1 + 1 + 2
    xd = lines[0].get_data_3d()
    np.testing.assert_allclose(xd[0], np.sin(toy_resp.time))
    assert len(ax.collections) >= 3  # one initial-point marker per run
    with pytest.raises(ValueError, match="labels"):
        plot_path_3d([toy_resp], labels=["a", "b"])
    with pytest.raises(ValueError, match="no euclidean"):
        plot_path_3d(rigid_body_resp())


def rigid_body_resp():
    ref = body_reference(T=0.2)
    return simulate(rigid_body(), GainController(K_BODY, ref), body_x0(), dt=0.02)


def test_plot_overlay(body_resp, tmp_path):
    other = rigid_body_resp()
    fig = plot_overlay([body_resp, other], metrics=["e_R", "psi_R"],
                       labels=["nominal", "short"], logy=True)
    axes = [a for a in fig.axes if a.get_visible()]
    assert len(axes) == 2 and axes[0].get_yscale() == "log"
    ln = axes[0].get_lines()
    assert [x.get_label() for x in ln] == ["nominal", "short"]
    np.testing.assert_allclose(ln[0].get_ydata(),
                               np.linalg.norm(body_resp.metrics["e_R"], axis=0))
    fig.savefig(tmp_path / "overlay.png")
    assert (tmp_path / "overlay.png").stat().st_size > 1000


def test_plot_needs_reference():
    resp = simulate(rigid_body(), None, body_x0(), (0.0, 0.1), dt=0.05)
    with pytest.raises(ValueError, match="no reference"):
        plot_errors(resp)
    with pytest.raises(TypeError, match="TrackingResponse"):
        plot_errors(np.zeros(3))


def test_states_plot_through_python_control(body_resp, toy_batch):
    cp = body_resp.plot(kind="states")
    assert len(cp.figure.axes) == 12 + 3  # states and inputs
    cp = toy_batch.plot(kind="states")  # one column per member
    assert len(cp.figure.axes) == (24 + 9) * 2
    line = cp.figure.axes[1].get_lines()[0]  # first state, second member
    np.testing.assert_array_equal(line.get_ydata(), toy_batch.states[0, 1])
    with pytest.raises(ValueError, match="kind"):
        body_resp.plot(kind="bode")
