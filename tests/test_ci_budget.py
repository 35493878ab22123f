"""CI's time budget for the slow suite (tests/conftest.py): a slow test that could no longer finish before the
deadline `.ci/run` sets is skipped, saying so; fast tests and runs without a deadline are never touched."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

import conftest


def _item(slow: bool):
    return SimpleNamespace(get_closest_marker=lambda name: object() if slow and name == "slow" else None)


def test_a_slow_test_is_skipped_when_less_than_its_margin_is_left(monkeypatch):
    """With 1 minute left of the deadline, a slow test is skipped with a reason naming the budget."""
    monkeypatch.setenv(conftest.CI_DEADLINE, str(time.time() + 60))
    with pytest.raises(pytest.skip.Exception, match="CI time budget"):
        conftest.pytest_runtest_setup(_item(slow=True))


def test_a_slow_test_runs_while_the_budget_allows_and_a_fast_one_always(monkeypatch):
    """With an hour left a slow test runs; with none left a fast test still runs; unset, nothing is skipped."""
    monkeypatch.setenv(conftest.CI_DEADLINE, str(time.time() + 3600))
    conftest.pytest_runtest_setup(_item(slow=True))
    monkeypatch.setenv(conftest.CI_DEADLINE, str(time.time() - 1))
    conftest.pytest_runtest_setup(_item(slow=False))
    monkeypatch.delenv(conftest.CI_DEADLINE)
    conftest.pytest_runtest_setup(_item(slow=True))
