"""Property-based tests (hypothesis): random damage to every shipped model file, and
random ``--set`` values, never give a traceback, an internal error, an exit status
other than 0, 1 or 2, a hang, or run code.

The examples are derandomized (the same ones on every run, so CI is repeatable) and
bounded in number to keep the suite fast; ``BG_PROPERTY_EXAMPLES=N`` runs N of each.
"""
import contextlib
import glob
import os
import signal

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bondgraph.cli import main

MODELS = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "models", "*.yaml")))
SENTINEL = "/tmp/bondgraph-property-test-pwned"
NASTY = ["nan", "-inf", "1e400", "-1", "0", "", "1/0", "log(0)", "sqrt(-1)", "x^", "((((",
         "__import__('os').system('touch " + SENTINEL + "')", "open('/etc/passwd')",
         "lambda: 0", "${HOME}", "0x10", "1_000", "e = f^3", "f + sin(f)", "Q", "\x00",
         "é", "R" * 300, "[", "{a: 1}", "!!python/object/apply:os.system"]
LEAVES = st.one_of(st.sampled_from(NASTY), st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(-10**6, 10**6), st.booleans(), st.none(),
                   st.text(alphabet="abQRt0123456789.+-*/^() ,=_", max_size=20),
                   st.lists(st.sampled_from(["Q", 0, 1, "x"]), max_size=3),
                   st.dictionaries(st.sampled_from(["value", "unit", "type", "dutty"]),
                                   st.sampled_from([1.0, "ohm", "R", "kg"]), max_size=2))
FAST = int(os.environ.get("BG_PROPERTY_EXAMPLES", "0")) or None


class Hang(BaseException):
    """Raised by the watchdog: not an Exception, so ``bg`` cannot swallow it."""


@contextlib.contextmanager
def watchdog(seconds):
    def fire(signum, frame):
        raise Hang(f"no answer within {seconds} s")
    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run_bg(capsys, argv, seconds=90):
    with watchdog(seconds):
        try:
            code = main(argv)
        except SystemExit as exc:                   # argparse's own refusals
            code = exc.code
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    if code == 2:
        assert err.strip(), argv                    # a refusal says why
    assert not os.path.exists(SENTINEL)
    return code, err


def _paths(node, path=()):
    """Every key path into a parsed model (mappings and lists)."""
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, path + (i,))


def _mutate(doc, path, op, value):
    if not path:
        return value if op == "replace" else {}
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if op == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return doc


def _examples(n):
    return FAST or n


def _settings(n):
    return settings(max_examples=_examples(n), deadline=None, derandomize=True,
                    database=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(params=MODELS, ids=os.path.basename)
def model(request):
    with open(request.param, encoding="utf-8") as fh:
        return request.param, fh.read()


def _simulate_args(path):
    return ["simulate", path, "--t-end", "2e-3", "--samples", "5", "--max-events", "20000",
            "--max-steps", "2000", "--max-modes", "16", "--quiet"]


@_settings(15)
@given(data=st.data())
def test_damaged_structure_never_breaks_the_front_door(model, data, tmp_path_factory,
                                                       capsys):
    path, text = model
    doc = yaml.safe_load(text)
    paths = list(_paths(doc))
    where = data.draw(st.sampled_from(paths), label="path")
    op = data.draw(st.sampled_from(["delete", "replace"]), label="op")
    value = data.draw(LEAVES, label="value")
    doc = _mutate(doc, where, op, value)
    f = tmp_path_factory.mktemp("mut") / os.path.basename(path)
    f.write_text(yaml.safe_dump(doc, allow_unicode=True, sort_keys=False), encoding="utf-8")
    code, _ = run_bg(capsys, ["check", str(f)])
    if code == 0:
        run_bg(capsys, _simulate_args(str(f)))


@_settings(30)
@given(data=st.data())
def test_damaged_text_never_breaks_the_front_door(model, data, tmp_path_factory, capsys):
    path, text = model
    cut = data.draw(st.integers(0, len(text)), label="cut")
    junk = data.draw(st.one_of(st.just(""), st.sampled_from(NASTY), st.binary(max_size=8)
                               .map(lambda b: b.decode("latin-1"))), label="junk")
    damaged = text[:cut] + junk + text[cut + data.draw(st.integers(0, 40), label="drop"):]
    f = tmp_path_factory.mktemp("txt") / os.path.basename(path)
    f.write_bytes(damaged.encode("utf-8", "surrogateescape"))
    run_bg(capsys, ["check", str(f)])


@_settings(15)
@given(data=st.data())
def test_random_set_values_never_break_the_front_door(model, data, capsys):
    path, text = model
    names = list((yaml.safe_load(text).get("parameters") or {}).keys())
    name = data.draw(st.sampled_from(names + ["no_such", "t", ""]), label="name")
    value = data.draw(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                st.sampled_from(["nan", "-0", "1e999", "abc", "1/0", ""])),
                      label="value")
    run_bg(capsys, _simulate_args(path) + ["--set", f"{name}={value}"])
