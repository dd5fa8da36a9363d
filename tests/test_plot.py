"""Plots of a run: the files, the default signals, units in the labels, and switching edges
drawn as vertical jumps (checked against the boost converter's circuit, by hand)."""
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bondgraph import load, plotting, simulate
from bondgraph.errors import ModelError
from bondgraph.plotting import _figure, plot_result

PNG = b"\x89PNG\r\n\x1a\n"
BOOST = os.path.join(os.path.dirname(__file__), "..", "models", "boost.yaml")
T_PWM = 1 / 20000.0                # the model's f_pwm, duty 0.5: Q turns off at T/2


@pytest.fixture(scope="module")
def boost():
    """Four PWM periods of the boost converter from rest, sampled at every event."""
    spec = load(BOOST)
    return spec, simulate(spec, 4 * T_PWM, samples="events")


def _line(fig, name):
    (line,) = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == f"signal-{name}"]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def test_png_svg_pdf_and_no_temp_files(boost, tmp_path):
    _, res = boost
    plot_result(res, tmp_path / "b.png")
    plot_result(res, tmp_path / "b.svg", ["L.f", "X.e"], {"L.f": "A"})
    plot_result(res, str(tmp_path / "b.pdf"), "C.e")
    assert (tmp_path / "b.png").read_bytes()[:8] == PNG
    assert (tmp_path / "b.pdf").read_bytes()[:5] == b"%PDF-"
    ids = {el.get("id") for el in ET.parse(tmp_path / "b.svg").getroot().iter()}
    assert {"signal-L.f", "signal-X.e"} <= ids
    assert sorted(os.listdir(tmp_path)) == ["b.pdf", "b.png", "b.svg"]


def test_default_signals_are_the_storages_coenergy_variables(boost):
    spec, res = boost
    # the boost converter stores energy in the inductor L (its current L.f) and the
    # capacitor C (its voltage C.e), declared in that order
    assert [e.name for e in spec.elements if e.type in ("I", "C")] == ["L", "C"]
    fig = _figure(res, plotting._chosen(res, None))
    assert [ax.get_ylabel() for ax in fig.axes] == ["L.f", "C.e"]
    fig = _figure(res, ["L.f", "C.e"], units={"L.f": "A"})
    assert [ax.get_ylabel() for ax in fig.axes] == ["L.f [A]", "C.e"]
    assert fig.axes[-1].get_xlabel() == "t [s]"


def test_switch_node_voltage_jumps_vertically_at_the_pwm_edge(boost):
    spec, res = boost
    p = {q.name: q.value for q in spec.parameters}
    fig = _figure(res, ["X.e", "L.f"])
    x, y = _line(fig, "X.e")
    _, i_l = _line(fig, "L.f")
    np.testing.assert_array_equal(x, res.t)        # the samples in order, nothing resampled
    te = T_PWM / 2                                 # Q turns off; the diode takes the current
    k = int(np.nonzero(np.isclose(x, te, rtol=0, atol=1e-15))[0][0])
    assert x[k + 1] == x[k]                        # two samples at the edge: a vertical segment
    assert i_l[k] == pytest.approx(i_l[k + 1], rel=1e-12) and i_l[k] > 1.0  # L keeps its current
    # before: Q conducts, the switch node sits at R_on*i_L above ground; after: the diode
    # conducts into the (still uncharged) capacitor, so v_X = v_C + V_f + R_d*i_L
    v_c = res["C.e"]
    assert y[k] == pytest.approx(p["R_on"] * i_l[k], rel=1e-9)
    assert y[k + 1] == pytest.approx(v_c[k + 1] + p["V_f"] + p["R_d"] * i_l[k + 1], rel=1e-9)
    assert y[k + 1] - y[k] > 0.5


def test_event_marks_only_for_a_few_events(boost, monkeypatch):
    _, res = boost
    events = np.unique(res.t_events)
    np.testing.assert_allclose(events, T_PWM / 2 * np.arange(1, 8), rtol=1e-12)

    def marks(fig):
        return [c for ax in fig.axes for c in ax.collections if c.get_gid() == "events"]

    fig = _figure(res, ["L.f", "C.e"])
    assert [len(c.get_segments()) for c in marks(fig)] == [7, 7]
    monkeypatch.setattr(plotting, "MAX_EVENT_LINES", 7)
    assert marks(_figure(res, ["L.f"])) == []


def test_bad_requests(boost, tmp_path):
    _, res = boost
    with pytest.raises(ModelError, match=r"no signal 'L\.F'.*did you mean 'L\.f'.*known: "):
        plot_result(res, tmp_path / "x.png", ["L.F"])
    with pytest.raises(ModelError, match=r"--plot .*x\.jpg: must end in \.png or \.svg or "
                                         r"\.pdf"):
        plot_result(res, tmp_path / "x.jpg")
    with pytest.raises(ModelError, match="no folder"):
        plot_result(res, tmp_path / "missing" / "x.png")
    assert os.listdir(tmp_path) == []


def test_failed_plot_leaves_the_old_file(boost, tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    _, res = boost
    target = tmp_path / "b.png"
    target.write_bytes(b"OLD")

    def half_written(self, fh, **kw):
        fh.write(PNG)
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", half_written)
    with pytest.raises(KeyboardInterrupt):
        plot_result(res, target)
    assert target.read_bytes() == b"OLD"
    assert os.listdir(tmp_path) == ["b.png"]
