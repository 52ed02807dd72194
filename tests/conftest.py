"""Markers of the suite: ``slow`` (over ~15 s each; the whole suite still runs them, ``-m "not slow"``
leaves them out for a quick pass)."""


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a test over ~15 s (deselect with -m 'not slow')")
