"""Test-session hooks: the long tests (``@pytest.mark.slow``, each 15 s or more on the 2-core machine)
run first, so that under pytest-xdist no worker is left with one long test at the end while the other
idles (``make test-unit`` took 9 min 18 s with them in file order, 7 min 49 s with them first; the CPU
time is the same)."""


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a test that takes 15 s or more; collected first")


def pytest_collection_modifyitems(config, items):
    # stable: the slow tests first, each group in file order (every xdist worker collects the same order)
    items[:] = sorted(items, key=lambda item: item.get_closest_marker("slow") is None)
