"""Shared fixtures: seeded sample runs for the estimator tests; Ctrl-C as a terminal gives it."""

from __future__ import annotations

import signal

import numpy as np
import pytest

from estimation import EstimatorSetup, SampleBlock


def pytest_configure(config: pytest.Config) -> None:
    """SIGINT back to Python's own handler when the suite was started with it ignored (the
    background of a non-interactive shell ignores it, and a process keeps an ignored signal
    across exec): the commands the tests start must see a Ctrl-C as a terminal's, and an ignored
    SIGINT is inherited, a handled one is reset to the default in the child."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def setup() -> EstimatorSetup:
    return EstimatorSetup()


@pytest.fixture
def noisy_block() -> SampleBlock:
    """A seeded run of 3000 ticks: a speed sweep with quantised encoder and noisy current/voltage."""
    rng = np.random.default_rng(1234)
    n = 3000
    t = np.arange(n) * 1e-3
    speed = 20.0 * np.sin(2 * np.pi * 1.5 * t) + 5.0
    angle = np.cumsum(speed) * 1e-3
    counts = np.floor(angle * 4096 / (2 * np.pi)).astype(np.int64)
    current = 0.02 + 0.02 * rng.standard_normal(n)
    voltage = 0.0234 * speed + 2.32 * 0.02 + 0.005 * rng.standard_normal(n)
    # capture times of the last edge: each tick's count change, stamped at a jittered instant within it
    changed = np.concatenate([[False], counts[1:] != counts[:-1]])
    stamps = np.where(changed, t - 1e-3 * rng.uniform(0.0, 1.0, n), -np.inf)
    edge = np.maximum.accumulate(stamps)
    return SampleBlock(t_s=t, counts=counts, current_A=current, voltage_V=voltage, edge_t_s=edge)
