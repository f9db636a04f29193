"""Options of the whole suite: ``--xbee-port`` names a real XBee for the ``hardware`` tests."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("uavmesh")
    group.addoption("--xbee-port", default=None, metavar="DEVICE",
                    help="serial device of a real DigiMesh XBee (API mode 1) for the "
                         "hardware tests; without it they are skipped")
    group.addoption("--xbee-baud", default=9600, type=int, metavar="BAUD",
                    help="the module's serial rate (BD; default 9600, the factory rate)")


@pytest.fixture
def xbee_url(request: pytest.FixtureRequest) -> str:
    """``xbee://PORT?baud=BAUD`` of the module named by ``--xbee-port``, else skip."""
    port = request.config.getoption("--xbee-port")
    if not port:
        pytest.skip("no real XBee: pass --xbee-port /dev/ttyUSB0")
    return f"xbee://{port}?baud={request.config.getoption('--xbee-baud')}"


def pytest_terminal_summary(
    terminalreporter: pytest.TerminalReporter, exitstatus: int, config: pytest.Config
) -> None:
    """Name the random test order's seed at the end, where ``-q`` runs (CI) still show it, so
    an order-dependent failure can be replayed."""
    seed = getattr(config.option, "randomly_seed", None)
    if isinstance(seed, int):
        terminalreporter.write_line(f"test order: replay with --randomly-seed={seed}")
