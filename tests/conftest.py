"""Suite-wide options: a temporary mode cache, long runs behind --runslow (deselected
without it); any skip fails the run."""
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
    """Without ``--runslow`` the long runs are deselected (reported as such), never skipped:
    a skip fails the run."""
    if config.getoption("--runslow"):
        return
    slow = [item for item in items if "slow" in item.keywords]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if "slow" not in item.keywords]


def pytest_sessionfinish(session, exitstatus):
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    skipped = reporter.stats.get("skipped", [])
    if skipped and session.exitstatus == 0:
        reporter.write_line(f"FAILED: {len(skipped)} test(s) skipped; a skipped check is "
                            "no check (is ngspice installed?)", red=True)
        session.exitstatus = 1
