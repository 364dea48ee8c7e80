"""Fixtures shared by the test files (pytest finds this file itself; helpers that are plain
functions live in tests/bodies.py and tests/commands.py, imported by name)."""

from __future__ import annotations

import os

import pytest
import torch

# Every figure the tests draw goes to files: no display on CI
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser):
    parser.addoption(
        "--runslow", action="store_true", default=False, help="also run the tests marked slow (.ci/run does)"
    )


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "slow: whole runs and long measurements (NGE runs, kill-and-resume at every phase, the "
        "notebook, the study grid, parity over sampled bodies; README.md says the same), left out of "
        "`python -m pytest -q`, run by `--runslow` (.ci/run)",
    )


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow (.ci/run runs every test)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def one_torch_thread():
    """torch on one thread for the test, as the NGE loop and two-runs-on-two-cores runs use it: tiny
    GraphConv batches, and a second OpenMP thread spins on a busy CPU."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def warp_device():
    """The Warp device kernel tests run on: the CPU device, or TAME_WARP_TEST_DEVICE (e.g. cuda:0)."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    return wp.get_device(os.environ.get("TAME_WARP_TEST_DEVICE", "cpu"))
