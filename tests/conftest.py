"""Suite-wide options: a temporary mode cache, long grids behind --runslow; any skip fails
the run."""
import os
import tempfile

import pytest


def pytest_configure(config):
    """Every test compiles into a cache of its own session (never the user's), and the
    default compiler starts empty."""
    if not os.environ.get("BONDGRAPH_TEST_KEEP_CACHE"):
        os.environ["BONDGRAPH_CACHE"] = tempfile.mkdtemp(prefix="bgtest-cache-")


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="run the long parameter grids")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(pytest.mark.skip(reason="long grid: needs --runslow"))


def pytest_sessionfinish(session, exitstatus):
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    skipped = [r for r in reporter.stats.get("skipped", [])
               if "needs --runslow" not in str(getattr(r, "longrepr", ""))]
    if skipped and session.exitstatus == 0:
        reporter.write_line(f"FAILED: {len(skipped)} test(s) skipped; a skipped check is "
                            "no check (is ngspice installed?)", red=True)
        session.exitstatus = 1
