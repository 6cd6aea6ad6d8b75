"""Data and convention tests of ltvgeo.plotting (matplotlib Agg, no display).

The conventions are python-control's: a new figure is pyplot's current one,
``ax=`` draws into given axes, the result is a ``control.ControlPlot``. The
data tests check that every line carries the metric it claims, with the
signal name and unit on the axes.
"""

import matplotlib

matplotlib.use("Agg")

import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ltvgeo.plotting import (  # noqa: E402
    plot_errors,
    plot_overlay,
    plot_path_3d,
    plot_response,
    plot_sphere,
)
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


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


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


def _visible(cp):
    return [a for a in cp.axes.ravel() if a is not None]


def test_plot_errors_lines_hold_metric_data(body_resp):
    cp = plot_errors(body_resp)
    assert isinstance(cp, control.ControlPlot)
    assert cp.figure is plt.gcf()  # registered with pyplot
    axes = _visible(cp)
    assert len(axes) == 3  # e_R, e_Omega, psi_R
    eR_lines = axes[0].get_lines()
    assert [ln.get_label() for ln in eR_lines] == [
        "$e_R$[0]", "$e_R$[1]", "$e_R$[2]"]
    for i, line in enumerate(eR_lines):
        np.testing.assert_array_equal(line.get_xdata(), body_resp.time)
        np.testing.assert_array_equal(line.get_ydata(), body_resp.metrics["e_R"][i])
    assert cp.lines[0, 0] == eR_lines
    np.testing.assert_array_equal(axes[2].get_lines()[0].get_ydata(),
                                  body_resp.metrics["psi_R"])
    # names and units; Ψ on a log scale, signed components linear
    assert axes[1].get_ylabel() == r"$e_\Omega$ [rad/s]"
    assert "Psi_R" in axes[2].get_ylabel() and axes[2].get_yscale() == "log"
    assert axes[0].get_yscale() == "linear"
    assert all(a.get_xlabel() == "t [s]" for a in axes)


def test_plot_errors_into_given_axes_and_subset(body_resp):
    fig, ax = plt.subplots(1, 2)
    cp = plot_errors(body_resp, metrics=["e_Omega", "psi_R"], ax=ax, title="mine")
    assert cp.figure is fig and list(cp.axes.ravel()) == list(ax)
    assert len(ax[0].get_lines()) == 3 and ax[1].get_yscale() == "log"
    assert fig.get_suptitle() == "mine"
    cp = plot_errors(body_resp, metrics=["psi_R"], logy=False)
    assert _visible(cp)[0].get_yscale() == "linear"
    with pytest.raises(ValueError, match="ax must hold 2 axes"):
        plot_errors(body_resp, metrics=["e_Omega", "psi_R"], ax=ax[:1])
    with pytest.raises(ValueError, match="unknown metric"):
        plot_errors(body_resp, metrics=["e_q"])


def test_log_axis_floor(body_resp):
    # exact zeros and round-off tails must not set a log axis' range: it
    # spans at most 12 decades below the largest value
    cp = plot_errors(body_resp, metrics=["psi_R"])
    lo, hi = _visible(cp)[0].get_ylim()
    top = np.max(body_resp.metrics["psi_R"])
    assert hi >= top and lo >= top * 1e-12 / 2


def test_plot_errors_product_space_and_batch(toy_resp, toy_batch):
    cp = plot_errors(toy_resp)
    axes = _visible(cp)
    assert len(axes) == 8
    # Euclidean error components are named by the inertial axes, with units
    assert [ln.get_label() for ln in axes[0].get_lines()] == ["x", "y", "z"]
    assert axes[0].get_ylabel() == "$e_x$ [m]"
    cp = plot_errors(toy_batch, metrics=["e_q", "psi_q"])
    axes = _visible(cp)
    assert len(axes[0].get_lines()) == 3 * 2  # 3 components x 2 members
    assert len(axes[1].get_lines()) == 2
    np.testing.assert_array_equal(axes[1].get_lines()[1].get_ydata(),
                                  toy_batch.metrics["psi_q"][1])


def test_response_plot_is_python_control_like(body_resp, tmp_path):
    cp = body_resp.plot()
    assert isinstance(cp, control.ControlPlot) and cp.figure is plt.gcf()
    plt.savefig(tmp_path / "errors.png", dpi=20)  # pyplot's savefig reaches it
    assert (tmp_path / "errors.png").stat().st_size > 1000
    fig, ax = plt.subplots(1, 3)
    assert body_resp.plot(ax=ax).figure is fig
    with pytest.raises(ValueError, match="kind"):
        body_resp.plot(kind="bode")
    with pytest.raises(ValueError, match="kind"):
        plot_response(body_resp, "bode")


def test_member_of_a_batch(toy_batch):
    one = toy_batch.member(1)
    assert not one.batch and one.ntraces == 0
    np.testing.assert_array_equal(one.states, toy_batch.states[:, 1])
    np.testing.assert_array_equal(one.inputs, toy_batch.inputs[:, 1])
    np.testing.assert_array_equal(one.s, toy_batch.s[:, 1])
    np.testing.assert_array_equal(one.metrics["e_q"], toy_batch.metrics["e_q"][:, 1])
    np.testing.assert_array_equal(one.metrics["psi_q"], toy_batch.metrics["psi_q"][1])
    assert one.outcome() == toy_batch.outcome()[1]
    assert one.state_labels == toy_batch.state_labels
    np.testing.assert_array_equal(toy_batch.member(-1).states, one.states)
    with pytest.raises(ValueError, match=r"b must be an integer in \[-2, 1\]"):
        toy_batch.member(2)
    with pytest.raises(TypeError, match="b must be"):
        toy_batch.member(1.0)
    with pytest.raises(ValueError, match="batch"):
        one.member(0)


def test_plot_sphere(toy_resp, toy_batch):
    cp = plot_sphere(toy_resp)
    ax3, ax2 = cp.axes[0]
    assert ax3.name == "3d" and ax2.name == "rectilinear"
    labels = [ln.get_label() for ln in ax3.get_lines()]
    assert labels == ["actual", "desired $q_d$"]
    actual, desired = ax3.get_lines()
    x, y, z = actual.get_data_3d()
    np.testing.assert_allclose(x**2 + y**2 + z**2, 1.0, atol=1e-12)
    np.testing.assert_array_equal(x, toy_resp.states[6])
    assert desired.get_linewidth() >= 2 * actual.get_linewidth()  # visible
    # the close-up maps angles from the mean desired direction (degrees):
    # a constant q_d sits at the origin, and |map(q)| = ∠(q, q_d)
    qd = toy_resp.reference.x[6:9, 0]
    u, v = ax2.get_lines()[0].get_data()
    ok = np.isfinite(u)
    ang = np.degrees(np.arccos(np.clip(qd @ toy_resp.states[6:9], -1, 1)))
    np.testing.assert_allclose(np.hypot(u, v)[ok], ang[: ok.size][ok], atol=1e-9)
    cp = plot_sphere([toy_batch], labels=["batch"], detail=False)
    assert cp.axes.shape == (1, 1)
    assert [ln.get_label() for ln in cp.axes[0, 0].get_lines()] == [
        "batch [0]", "batch [1]", "desired $q_d$"]
    with pytest.raises(ValueError, match="so3"):
        plot_sphere(toy_resp, component="R")


def test_plot_path_3d(toy_resp, toy_batch):
    cp = plot_path_3d([toy_resp, toy_batch], labels=["single", "batch"])
    ax = cp.axes[0, 0]
    lines = ax.get_lines()
    assert len(lines) == 1 + 1 + 2
    assert cp.legend[0, 0].get_texts()[0].get_text() == "desired"
    desired = [ln for ln in lines if ln.get_label() == "desired"][0]
    np.testing.assert_allclose(desired.get_data_3d()[0], np.sin(toy_resp.time))
    # equal axes: one cube
    spans = [np.diff(f())[0] for f in (ax.get_xlim, ax.get_ylim, ax.get_zlim)]
    np.testing.assert_allclose(spans, spans[0], rtol=1e-12)
    assert ax.get_xlabel() == "x x [m]"
    assert len(ax.collections) >= 3  # one initial-point marker per run
    with pytest.raises(ValueError, match="labels"):
        plot_path_3d([toy_resp], labels=["a", "b"])
    with pytest.raises(ValueError, match="no euclidean"):
        plot_path_3d(rigid_body_resp())


def test_plot_path_3d_clips_a_far_run(toy_resp):
    # a run that goes 100x farther than the desired path is drawn until it
    # leaves the cube, and its legend says so; the cube stays small
    far = _shifted(toy_resp, 100.0)
    cp = plot_path_3d([toy_resp, far], labels=["near", "far"])
    ax = cp.axes[0, 0]
    texts = [t.get_text() for t in cp.legend[0, 0].get_texts()]
    assert texts[1] == "near" and texts[2].startswith("far (leaves the plot at t =")
    assert np.diff(ax.get_xlim())[0] < 20.0


def _shifted(resp, dist):
    import copy

    out = copy.copy(resp)
    x = np.array(resp.x, dtype=float)
    x[0] = x[0] + dist * np.linspace(0, 1, x.shape[1])  # drifts away
    out.x = x
    return out


def rigid_body_resp():
    ref = body_reference(T=0.2)
    return simulate(rigid_body(), GainController(K_BODY, ref), body_x0(), dt=0.02)


def test_plot_overlay(body_resp):
    other = rigid_body_resp()
    cp = plot_overlay([body_resp, other], metrics=["e_R", "psi_R"],
                      labels=["nominal", "short"])
    axes = _visible(cp)
    assert len(axes) == 2 and all(a.get_yscale() == "log" for a in axes)
    assert axes[0].get_ylabel() == r"$\|e_R\|$ [-]"
    ln = axes[0].get_lines()
    assert [x.get_label() for x in ln] == ["nominal", "short"]
    np.testing.assert_allclose(ln[0].get_ydata(),
                               np.linalg.norm(body_resp.metrics["e_R"], axis=0))


def test_plot_needs_reference():
    resp = simulate(rigid_body(), None, body_x0(), (0.0, 0.1), dt=0.05)
    with pytest.raises(ValueError, match="no reference"):
        plot_errors(resp)
    with pytest.raises(TypeError, match="TrackingResponse"):
        plot_errors(np.zeros(3))


def test_states_plot_through_python_control(body_resp):
    cp = body_resp.plot(kind="states")
    assert isinstance(cp, control.ControlPlot)
    assert len(cp.figure.axes) == 12 + 3  # states and inputs
    line = cp.figure.axes[0].get_lines()[0]
    np.testing.assert_array_equal(line.get_ydata(), body_resp.states[0])
