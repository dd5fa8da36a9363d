"""``bg draw``: the DOT text against causality reasoned by hand, the files dot and matplotlib
write, the fallback from dot, atomic output and the options' errors."""
import argparse
import io
import os
import re
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bondgraph import Model, load
from bondgraph.draw import _geometry, add_parser, cmd_draw, draw, to_dot
from bondgraph.errors import ModelError

PNG = b"\x89PNG\r\n\x1a\n"
BRAKING = os.path.join(os.path.dirname(__file__), "..", "models", "pwm_braking.yaml")
_EDGE = re.compile(r'^\s*"(\w+)" -> "(\w+)" \[(.*)\];$')
_NODE = re.compile(r'^\s*"(\w+)" \[(.*)\];$')
_ATTR = re.compile(r'(\w+)="((?:[^"\\]|\\.)*)"')


def parse_dot(text):
    """``(nodes, edges)``: node -> attributes, bond id -> (tail, head, attributes)."""
    nodes, edges = {}, {}
    for line in text.splitlines():
        if m := _EDGE.match(line):
            attrs = dict(_ATTR.findall(m.group(3)))
            edges[attrs["id"]] = (m.group(1), m.group(2), attrs)
        elif m := _NODE.match(line):
            nodes[m.group(1)] = dict(_ATTR.findall(m.group(2)))
    return nodes, edges


def stroke_end(edge):
    """Where the DOT edge draws its causal stroke (a ``tee``): "head" or "tail"."""
    _, _, a = edge
    at_head, at_tail = "tee" in a["arrowhead"], "tee" in a.get("arrowtail", "")
    assert at_head != at_tail, f"exactly one causal stroke per bond: {a}"
    assert a.get("dir") == "both" or at_head
    return "head" if at_head else "tail"


def one_loop(storage):
    """Se V into a 1-junction j with R and an I or a C: bonds b1 V->j, b2 j->R, b3 j->X."""
    m = Model(f"r{storage.lower()}")
    m.parameters(V=1.0, R=1.0, X=1.0)
    m.Se("V", "V")
    m.junction1("j")
    m.R("R", "R")
    m.add("X", storage, value="X")
    m.bonds("V -> j", "j -> R", "j -> X")
    return m.spec()


def drive():
    """Sf w imposing the speed of a shaft (1-junction) with an inertia J and a damper b."""
    m = Model("drive")
    m.parameters(w=1.0, J=1.0, b=1.0)
    m.Sf("w", "w")
    m.junction1("shaft")
    m.I("J", "J")
    m.R("b", "b")
    m.bonds("w -> shaft", "shaft -> J", "shaft -> b")
    return m.spec()


# -- causal strokes, by hand ---------------------------------------------------------------
def test_rl_strokes_reasoned_by_hand():
    # The Se imposes its effort on j: stroke at j (head of b1). The I in integral causality
    # receives effort (integrates it to its flow): stroke at X (head of b3). Its flow is then
    # the flow of the 1-junction, so j imposes that flow on R, which returns effort into j:
    # stroke at j (tail of b2).
    _, edges = parse_dot(to_dot(one_loop("I")))
    assert {b: stroke_end(e) for b, e in edges.items()} == \
        {"b1": "head", "b2": "tail", "b3": "head"}


def test_rc_strokes_reasoned_by_hand():
    # A C in integral causality receives flow and returns its effort: stroke at j (tail of
    # b3). Only R is left to set the 1-junction's flow: it receives the effort (head of b2).
    _, edges = parse_dot(to_dot(one_loop("C")))
    assert {b: stroke_end(e) for b, e in edges.items()} == \
        {"b1": "head", "b2": "head", "b3": "tail"}


def test_flow_source_slaves_the_inertia():
    # An Sf imposes flow, so it receives the effort: stroke at w (tail of b1). The shaft's
    # flow is the source's: J receives flow (derivative causality) and b receives flow, both
    # returning effort into the shaft (tails of b2 and b3).
    nodes, edges = parse_dot(to_dot(drive()))
    assert {b: stroke_end(e) for b, e in edges.items()} == \
        {"b1": "tail", "b2": "tail", "b3": "tail"}
    assert nodes["J"]["label"] == "I:J [derivative causality]"
    assert nodes["b"]["label"] == "R:b" and nodes["shaft"]["label"] == "1:shaft"


def test_every_bond_once_tail_to_head_with_its_half_arrow_at_the_head():
    spec = load(BRAKING)
    nodes, edges = parse_dot(to_dot(spec))
    assert {b: e[:2] for b, e in edges.items()} == \
        {b.name: (b.tail, b.head) for b in spec.bonds}
    for b, (_, _, a) in edges.items():
        assert "lvee" in a["arrowhead"] and "vee" not in a["arrowtail"], b
        assert a["label"] == b
    assert {n: a["label"].split(" [")[0] for n, a in nodes.items()} == \
        {e.name: f"{e.type}:{e.name}" for e in spec.elements}


def _strokes_at(spec, mode):
    """junction -> how many of its bonds carry the stroke at the junction's own end."""
    _, edges = parse_dot(to_dot(spec, mode))
    count, degree = {}, {}
    for tail, head, a in edges.values():
        at = head if stroke_end((tail, head, a)) == "head" else tail
        for end in (tail, head):
            degree[end] = degree.get(end, 0) + 1
            count[end] = count.get(end, 0) + (end == at)
    return count, degree, edges


def test_junction_rules_and_mode_on_pwm_braking():
    # An on 1-junction has one bond imposing its flow (the stroke away from it) and receives
    # the effort of all others; an on 0-junction receives exactly one effort. An off
    # 1-junction imposes zero flow on every bond, so all its strokes are at its own end.
    spec = load(BRAKING)
    switched = {e.name: e.switch for e in spec.elements if e.switch}
    for mode in ({}, {"Q": False}):
        count, degree, _ = _strokes_at(spec, mode)
        for e in spec.elements:
            if e.type == "0":
                assert count[e.name] == 1, (mode, e.name)
            elif e.type == "1":
                off = mode.get(switched.get(e.name), True) is False
                assert count[e.name] == degree[e.name] - (0 if off else 1), (mode, e.name)
    _, _, on = _strokes_at(spec, {})
    _, _, off = _strokes_at(spec, {"Q": False})
    changed = {b for b in on if stroke_end(on[b]) != stroke_end(off[b])}
    at_channels = {b.name for b in spec.bonds if {b.tail, b.head} & {"Q1", "Q2"}}
    assert len(at_channels) == 4 and changed and changed <= at_channels
    nodes, _ = parse_dot(to_dot(spec, {"Q": False}))
    assert nodes["Q1"]["label"] == "1:Q1 [switch Q off]"
    assert nodes["D3"]["label"] == "1:D3 [switch D3 on]"


# -- files -------------------------------------------------------------------------------
def _cli(*argv):
    ap = argparse.ArgumentParser(prog="bg")
    add_parser(ap.add_subparsers(dest="command", required=True))
    out = io.StringIO()
    code = cmd_draw(ap.parse_args(list(argv)), out)
    return code, out.getvalue()


def _svg_texts(path):
    root = ET.parse(path).getroot()        # valid XML
    assert root.tag.endswith("svg")
    return {t.text for t in root.iter() if t.text and t.tag.endswith("text")}, \
        {el.get("id") for el in root.iter()}


def test_dot_svg_and_png_from_the_command_line(tmp_path):
    assert shutil.which("dot"), "Graphviz's dot is needed for this test"
    svg = tmp_path / "braking.svg"
    code, out = _cli("draw", BRAKING, "-o", str(svg), "--mode", "Q=off")
    assert code == 0
    assert out == (f"drew 'pwm_braking' (26 elements, 26 bonds, mode Q off, DQ1 on, DQ2 on, "
                   f"D3 on, D4 on) to {svg} with dot\n")
    texts, ids = _svg_texts(svg)
    assert {"R:Rm", "Sf:omega_k", "1:Q1 [switch Q off]", "C:Cuc"} <= texts
    assert {f"b{i}" for i in range(1, 27)} <= ids
    png = tmp_path / "braking.png"
    assert draw(load(BRAKING), png, engine="dot") == "dot"
    assert png.read_bytes()[:8] == PNG
    assert sorted(os.listdir(tmp_path)) == ["braking.png", "braking.svg"]   # no temp files


def test_matplotlib_when_dot_is_not_on_path(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    png, svg = tmp_path / "rc.png", tmp_path / "rc.svg"
    assert draw(one_loop("C"), png) == "matplotlib"
    assert png.read_bytes()[:8] == PNG
    assert draw(one_loop("C"), svg) == "matplotlib"
    _, ids = _svg_texts(svg)
    assert {"element-V", "element-X", "stroke-b1", "halfarrow-b3", "bond-b2"} <= ids
    assert sorted(os.listdir(tmp_path)) == ["rc.png", "rc.svg"]
    with pytest.raises(ModelError, match="--engine dot: .*not on PATH"):
        draw(one_loop("C"), png, engine="dot")


def test_matplotlib_geometry_puts_strokes_and_barbs_where_they_belong():
    spec = one_loop("C")
    g = _geometry(spec)
    expected = {"b1": "j", "b2": "R", "b3": "j"}         # as reasoned for the RC loop above
    for b in spec.bonds:
        geo = g["bonds"][b.name]
        assert geo["receiver"] == expected[b.name]
        end = geo["end"] if expected[b.name] == b.head else geo["start"]
        assert np.allclose(np.mean(geo["stroke"], axis=0), end)
        assert np.allclose(geo["barb"][0], geo["end"])    # the half-arrow at the head
        p, q = np.asarray(g["pos"][b.tail]), np.asarray(g["pos"][b.head])
        assert np.linalg.norm(geo["end"] - q) < np.linalg.norm(geo["end"] - p)


def _fake_dot(tmp_path):
    bindir = tmp_path / "bin"
    bindir.mkdir()
    exe = bindir / "dot"
    exe.write_text("#!/bin/sh\necho 'Error: <stdin>: syntax error in line 1' >&2\nexit 3\n")
    exe.chmod(0o755)
    return bindir


def test_failing_dot_falls_back_or_refuses(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(_fake_dot(tmp_path)))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    target = out_dir / "braking.svg"
    code, out = _cli("draw", BRAKING, "-o", str(target))
    assert code == 0 and out.endswith(f"to {target} with matplotlib\n")
    err = capsys.readouterr().err
    assert err.startswith("bg draw: warning: dot failed") and "Traceback" not in err
    ET.parse(target)
    target.write_text("OLD")
    with pytest.raises(ModelError, match="--engine dot: .*status 3.*syntax error"):
        draw(one_loop("I"), target, engine="dot")
    assert target.read_text() == "OLD"                    # an existing file survives
    assert os.listdir(out_dir) == ["braking.svg"]


def test_interrupted_draw_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    target = tmp_path / "rl.png"
    target.write_bytes(b"OLD")

    def half_written(self, fh, **kw):
        fh.write(PNG + b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", half_written)
    with pytest.raises(KeyboardInterrupt):
        draw(one_loop("I"), target, engine="matplotlib")
    assert target.read_bytes() == b"OLD"
    assert os.listdir(tmp_path) == ["rl.png"]


def test_options_are_checked_before_drawing(tmp_path, monkeypatch):
    import bondgraph.draw as d

    def no_drawing(*a, **k):
        raise AssertionError("drawing started")

    monkeypatch.setattr(d, "to_dot", no_drawing)
    with pytest.raises(ModelError, match=r"-o .*rl\.pdf: must end in \.svg or \.png"):
        draw(one_loop("I"), tmp_path / "rl.pdf")
    with pytest.raises(ModelError, match="-o .*: no folder"):
        draw(one_loop("I"), tmp_path / "missing" / "rl.svg")
    with pytest.raises(ModelError, match=r"-o .*: no folder"):
        _cli("draw", "no/such/model.yaml", "-o", str(tmp_path / "missing" / "x.svg"))
    with pytest.raises(ModelError, match="--engine 'neato'"):
        draw(one_loop("I"), tmp_path / "rl.svg", engine="neato")
    assert os.listdir(tmp_path) == []


def test_bad_modes(tmp_path):
    with pytest.raises(ModelError, match="unknown switch.*Z"):
        to_dot(load(BRAKING), {"Z": False})
    with pytest.raises(ModelError, match="--mode 'Q=of'"):
        _cli("draw", BRAKING, "-o", str(tmp_path / "x.svg"), "--mode", "Q=of")
    assert os.listdir(tmp_path) == []


def test_matplotlib_layout_separates_parallel_bonds_and_components():
    m = Model("par")
    m.parameters(V=1.0, R=1.0, C=1.0, E=1.0, R2=1.0)
    m.Se("V", "V")
    m.junction0("a")
    m.junction1("b")
    m.R("R", "R")
    m.C("C", "C")
    m.Se("E", "E")
    m.R("R2", "R2")
    m.bonds("V -> a", "a -> b", "b -> a", "b -> R", "a -> C", "E -> R2")
    g = _geometry(m.spec())
    xy = np.array(list(g["pos"].values()))
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 1e9
    assert gaps.min() > 0.5                 # no two elements on top of each other
    b2, b3 = g["bonds"]["b2"], g["bonds"]["b3"]
    mid2, mid3 = (b2["start"] + b2["end"]) / 2, (b3["start"] + b3["end"]) / 2
    assert np.linalg.norm(mid2 - mid3) > 0.1   # the two bonds between a and b are apart
