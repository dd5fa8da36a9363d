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
