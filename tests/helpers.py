"""Small helpers shared by the tests (not references: those are in tests/reference/)."""
from bondgraph.cli import main


def run_cli(capsys, *argv):
    """``bg *argv`` in-process, as a user runs it: ``(exit status, stdout, stderr)``."""
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err
