"""Suite-wide options: long grids behind --runslow; any skip fails the run."""
import pytest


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
