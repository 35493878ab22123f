"""Shared fixtures: a temporary MLflow store and a Hydra compose helper on the project's conf/ folder."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from collections.abc import Callable, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's conf/ folder."""


@pytest.fixture(scope="session")
def _empty_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An SQLite file with MLflow's schema, created once per session (a new schema takes ~1.5 s)."""
    from qpp import tracking

    path = tmp_path_factory.mktemp("template") / "mlflow.db"
    tracking.client("sqlite:///" + str(path)).search_experiments()
    return path


@pytest.fixture
def tmp_store(tmp_path: Path, _empty_store: Path) -> str:
    """An absolute ``sqlite:///`` tracking URI of a fresh, empty store in the test's tmp folder."""
    import shutil

    path = tmp_path / "store" / "mlflow.db"
    path.parent.mkdir(parents=True)
    shutil.copyfile(_empty_store, path)
    return "sqlite:///" + str(path)


def compose_config(overrides: Sequence[str] = (), return_hydra_config: bool = False):
    """The primary config composed with Hydra's compose API and `overrides` (schemas registered)."""
    from hydra import compose, initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=return_hydra_config)


@pytest.fixture
def compose() -> Callable[..., object]:
    """`compose_config` as a fixture: ``compose(["algorithm=sspfq", "seed=3"])``."""
    return compose_config
