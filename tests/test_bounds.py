"""Every numeric config key has a bound a run can meet, stated beside the key and checked before the first job;
sweep sizes, joblib's worker count and the report's bootstrap too; a run whose Q table turns non-finite FAILS."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import os
import re
import subprocess
import sys
import typing

import numpy as np
import pytest

from conftest import compose_config, run_pipeline
from qpp.config import Config, ConfigError
from qpp.config.bounds import BOUNDS, REPORT_BOUNDS, Bound, bound_texts, check_bound, check_bounds
from qpp.config import algorithm_config, check_ranges
from qpp import switches
from qpp.run import DivergedError, check_config


def _numeric_fields(cls, prefix=""):
    """(key, dataclass, field name) of every int or float field of the schema, Optional ones included."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        inner = args[0] if typing.get_origin(kind) is typing.Union and len(args) == 1 else kind
        if dataclasses.is_dataclass(inner):
            yield from _numeric_fields(inner, f"{prefix}{f.name}.")
        elif inner in (int, float):
            yield f"{prefix}{f.name}", cls, f.name


def _docstring(cls, name: str) -> str:
    """The string literal right after field `name` in the class's source."""
    body = ast.parse(inspect.getsource(cls)).body[0].body
    for i, node in enumerate(body):
        if isinstance(node, ast.AnnAssign) and node.target.id == name and i + 1 < len(body):
            doc = body[i + 1]
            if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
                return str(doc.value.value)
    return ""


def test_every_numeric_config_key_has_a_bound_stated_in_its_docstring():
    """No int or float field of the schema without a bound (BOUNDS, or its switch's descriptor), and each field's
    docstring says it."""
    fields = list(_numeric_fields(Config))
    texts = bound_texts()
    assert len(fields) > 40
    missing = [key for key, _, _ in fields if key not in texts]
    assert missing == []
    undocumented = [key for key, cls, name in fields if texts[key] not in _docstring(cls, name)]
    assert undocumented == []
    assert set(texts) == {key for key, _, _ in fields}  # no bound of a key the schema lost
    assert not set(BOUNDS) & {f"algorithm.{s.node}.{r.key}" for s in switches.SWITCHES for r in s.ranges}


SWITCH_RANGES = [(s.node, r) for s in switches.SWITCHES for r in s.ranges if not r.choices]


@pytest.mark.parametrize("node,r", SWITCH_RANGES, ids=[f"{n}.{r.key}" for n, r in SWITCH_RANGES])
def test_each_switch_key_takes_its_upper_end_and_refuses_beyond_it(node, r):
    """Every interval of a switch's descriptor is bounded above: its end passes, twice it and one more is refused."""
    assert r.high is not None
    both = {"n_max": r.high} if r.key == "n_min" else {}  # n_max >= n_min
    check_ranges(algorithm_config({node: {r.key: r.high, **both}}))
    beyond = r.high + 1 if isinstance(r.high, int) else r.high * 2 + 1.0
    with pytest.raises(ConfigError, match=rf"^config key algorithm\.{node}\.{r.key}=.*: must be {re.escape(r.rule)}$"):
        check_ranges(algorithm_config({node: {r.key: beyond}}))


@pytest.mark.parametrize("key", sorted(BOUNDS))
def test_each_bound_takes_its_ends_and_refuses_beyond_them(key):
    b = BOUNDS[key]
    integer = isinstance(b.lo, int)
    check_bound(key, b.hi, b, ConfigError)
    if not b.open_lo:
        check_bound(key, b.lo, b, ConfigError)
    beyond = b.hi + 1 if integer else b.hi * 2 + 1.0
    with pytest.raises(ConfigError, match=rf"^config key {key}=.*: must be .*{re.escape(b.text())}"):
        check_bound(key, beyond, b, ConfigError)
    with pytest.raises(ConfigError, match="must be"):
        check_bound(key, b.lo - 1 if integer else (b.lo if b.open_lo else b.lo - 1.0), b, ConfigError)



def test_a_bound_refuses_nan_floats_for_integers_and_booleans():
    b = Bound(1, 10)
    for value in (math.nan, 3.0, True, "3"):
        with pytest.raises(ConfigError, match="must be an integer in \\[1, 10\\]"):
            check_bound("k", value, b, ConfigError)
    with pytest.raises(ConfigError, match="must be a number in"):
        check_bound("k", math.nan, Bound(0.0, 1.0), ConfigError)


@pytest.mark.parametrize("override,key", [
    ("algorithm.rewards.move=-1e308", "algorithm.rewards.move"),
    ("algorithm.dyna2.rollouts=1000000000000", "algorithm.dyna2.rollouts"),
    ("algorithm.model.n=1000000000000", "algorithm.model.n"),
    ("algorithm.apf.m=1000", "algorithm.apf.m"),
    ("seed=-1", "seed"),
])
def test_huge_or_negative_values_of_the_config_are_refused_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=rf"^config key {re.escape(key)}=.*: must be "):
        check_config(compose_config([override]))


@pytest.mark.parametrize("overrides,key", [
    (["map=generated", "map.kind=random", "map.size=100000"], "map.size"),
    (["map=random", "map.random.size=100000"], "map.random.size"),
])
def test_maps_too_large_for_memory_are_refused_before_they_are_drawn(overrides, key):
    with pytest.raises(ConfigError, match=rf"^config key {re.escape(key)}=100000: must be in \[\d, 1024\]"):
        check_config(compose_config(overrides))


@pytest.mark.parametrize("args,needle", [
    (["-m", "seed=range(0,100000000)"], "the sweep has 100_000_000 jobs (seed: 100_000_000 values): at most 100_000"),
    (["-m", "seed=0,1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=0"], "hydra.launcher.n_jobs=0: must be"),
    (["algorithm.rewards.move=-1e308"], "algorithm.rewards.move=-1e+308: must be in [-1e6, 1e6]"),
])
def test_sweep_size_workers_and_values_are_one_line_exit_2_before_any_work(tmp_path, args, needle):
    proc = run_pipeline([*args, f"tracking.uri=sqlite:///{tmp_path}/s.db", f"hydra.sweep.dir={tmp_path / 'sw'}"],
                        cwd=tmp_path, timeout=600)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert proc.returncode == 2 and len(errors) == 1 and needle in errors[0], proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr and not (tmp_path / "s.db").exists()


def test_a_bootstrap_outside_its_bound_is_one_line_exit_2(tmp_path):
    """python -m pipelines.report report.bootstrap=nan: one line naming the key, exit 2, no report."""
    proc = subprocess.run([sys.executable, "-m", "pipelines.report", "report.bootstrap=nan",
                           f"tracking.uri=sqlite:///{tmp_path}/none.db"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600, env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"})
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr[-3000:]
    assert "report.bootstrap=nan: must be an integer in [1, 100_000]" in errors[0]
    assert not list(tmp_path.rglob("REPORT.md"))


@pytest.mark.parametrize("value,needle", [(-1, "must be in [1, 100_000]"), (10**12, "must be in [1, 100_000]"),
                                          (1e12, "must be an integer in [1, 100_000]")])
def test_negative_or_huge_bootstraps_are_refused(value, needle):
    """-1 would drop every interval silently, 1e12 exhaust memory: refused naming the key."""
    with pytest.raises(ConfigError, match=re.escape(f"config key report.bootstrap={value!r}: {needle}")):
        check_bounds({"report": {"bootstrap": value, "seed": 0}}, REPORT_BOUNDS, ConfigError)


def test_check_bounds_skips_unset_keys_and_walks_nested_mappings():
    bounds = {"a.b": Bound(0, 3), "a.c": Bound(0, 3)}
    check_bounds({"a": {"b": 2, "c": None}}, bounds, ConfigError)
    with pytest.raises(ConfigError, match="a.b=4"):
        check_bounds({"a": {"b": 4}}, bounds, ConfigError)
    assert set(REPORT_BOUNDS) == {"report.bootstrap", "report.seed"}


def test_a_run_whose_q_table_turns_non_finite_fails_with_that_reason(tmp_store, monkeypatch):
    """Training that leaves a NaN in the Q table: the run ends FAILED, tag qpp.error names the NaN count; run_job
    raises DivergedError (exit status 1), never FINISHED."""
    import qpp.learn
    from conftest import all_runs
    from qpp.run import run_job

    real = qpp.learn.train

    def diverging(*args, **kwargs):
        result = real(*args, **kwargs)
        result.q_table[0, 0] = np.nan
        result.q_table[1, 1] = np.inf
        return result

    monkeypatch.setattr(qpp.learn, "train", diverging)
    with pytest.raises(DivergedError, match=r"turned non-finite during training \(1 NaN, 1 infinite of") as info:
        run_job(compose_config(["train.max_episodes=20", f"tracking.uri={tmp_store}"]), show_progress=False)
    assert info.value.exit_code == 1 and info.value.run_id
    (run,) = all_runs(tmp_store)
    assert run.info.status == "FAILED" and "1 NaN, 1 infinite" in run.data.tags["qpp.error"]
