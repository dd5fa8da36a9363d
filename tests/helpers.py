"""Small helpers shared by the tests (not references: those are in tests/reference/)."""
from bondgraph.cli import main


def run_cli(capsys, *argv):
    """``bg *argv`` in-process, as a user runs it: ``(exit status, stdout, stderr)``."""
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def nocol(text: str) -> str:
    """``text`` with the columns of its ``file:line:column`` locations dropped, for
    assertions written against ``file:line`` (the line is the point; the column is tested
    in tests/test_loader.py)."""
    import re
    return re.sub(r"(\.yaml:\d+):\d+:", r"\1:", text)


def model_text(name: str) -> str:
    """The text of ``models/<name>.yaml`` with its ``include`` written in place: the included
    parameters at the top of its ``parameters`` section, under a comment line, as the
    shipped models were written before they shared Table I. For tests that edit a model's
    text and load it from elsewhere (an included file is found next to the model only)."""
    import os
    import re
    models = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
    text = open(os.path.join(models, f"{name}.yaml"), encoding="utf-8").read()
    m = re.search(r"^include: (\S+).*\n", text, re.M)
    if m is None:
        return text
    included = open(os.path.join(models, m.group(1)), encoding="utf-8").read()
    block = included[included.index("parameters:\n") + len("parameters:\n"):]
    text = text[:m.start()] + text[m.end():]
    head = "parameters:\n"
    at = text.index(head) + len(head)
    return text[:at] + f"  # {m.group(1)}\n" + block + text[at:]
