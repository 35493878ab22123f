"""Every MLflow tag, summary metric and per-episode field name is written once, in `qpp.tracking.schema`.

`literal_names` walks a module's syntax tree and returns every string literal equal to such a name (or to its
``metrics.``/``tags.``/``train/``/``source/`` form); the sources of qpp/ and pipelines/ must have none but those
`ALLOWED` names, each with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from qpp.learn import convergence, episode
from qpp.learn.result import RECORD_FIELDS
from qpp.tracking import schema

ROOT = Path(__file__).resolve().parents[1]
SCHEMA_FILE = ROOT / "qpp" / "tracking" / "schema.py"

TAGS = frozenset(v for k, v in vars(schema).items()
                 if k.isupper() and isinstance(v, str) and v.startswith(("qpp.", "mlflow.")))
FIELDS = frozenset(schema.RECORD_FIELDS)
METRICS = frozenset(schema.SUMMARY_METRICS)
NAMES = frozenset(
    TAGS | FIELDS | METRICS | {schema.TRAIN_PREFIX, schema.SOURCE_PREFIX}
    | {f"tags.{t}" for t in TAGS} | {f"metrics.{m}" for m in METRICS}
    | {schema.SOURCE_PREFIX + m for m in METRICS} | {f"metrics.{schema.SOURCE_PREFIX}{m}" for m in METRICS}
    | {schema.TRAIN_PREFIX + f for f in schema.SERIES} | {schema.SOURCE_PREFIX + schema.TRAIN_PREFIX + f
                                                          for f in schema.SERIES})
"""The names a literal must not spell out. (The tuning trials' own metrics, `schema.TUNE_*`, are generic words,
``runs``, ``updates``, that also name report columns: defined in the schema, not checked here.)"""

ALLOWED = {
    # the report's outcome vocabulary: a run "converged" (or was censored), defined once in its OUTCOMES
    ("qpp/report/runs.py", "converged"),
    # config group names and a choice of §4 B's `when`: config vocabulary, not record fields
    ("qpp/switches.py", "learning_rate"),
    ("qpp/switches.py", "subtargets"),
    ("qpp/switches.py", "epsilon"),
    ("qpp/switches.py", "episode"),
    # the optimal-policy check's own result keys (`qpp.mdp.policy_check`), not a run's record
    ("qpp/mdp.py", "steps"),
    ("qpp/mdp.py", "optimal_length"),
    ("pipelines/maps.py", "steps"),
    ("pipelines/maps.py", "optimal_length"),
}
"""(file, literal) pairs where the literal is not the schema's name but a word that happens to equal one."""


def literal_names(path: Path, names: frozenset[str] = NAMES) -> list[tuple[int, str]]:
    """(line, literal) of every string literal of `path` that equals one of `names`; the entries of ``__all__``
    (exported function names) are not names of the schema."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets) and node.value is not None:
                skip |= {id(n) for n in ast.walk(node.value)}
    return sorted((node.lineno, node.value) for node in ast.walk(tree)
                  if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names
                  and id(node) not in skip)


def _sources() -> list[Path]:
    return sorted(p for d in ("qpp", "pipelines") for p in (ROOT / d).rglob("*.py") if p != SCHEMA_FILE)


def test_no_module_spells_out_a_schema_name():
    """No source of qpp/ or pipelines/ but schema.py writes a tag, metric or field name as a literal."""
    found = [f"{p.relative_to(ROOT)}:{line}: {text!r}" for p in _sources() for line, text in literal_names(p)
             if (p.relative_to(ROOT).as_posix(), text) not in ALLOWED]
    assert found == [], "use the qpp.tracking.schema constant:\n" + "\n".join(found)


def test_every_allowed_literal_is_still_there():
    """Each allow-list entry still matches a literal of its file (a stale entry would hide a new one)."""
    present = {(p.relative_to(ROOT).as_posix(), text) for p in _sources() for _, text in literal_names(p)}
    assert sorted(ALLOWED - present) == []


@pytest.mark.parametrize("source, expected", [
    ('x = run.data.metrics["train_seconds"]\n', [(1, "train_seconds")]),
    ('\n\ntags = {"qpp.preset": p}\n', [(3, "qpp.preset")]),
    ('col = "metrics.env_steps"\n', [(1, "metrics.env_steps")]),
    ('key = "train/steps"\n', [(1, "train/steps")]),
    ('__all__ = ["free_cells"]\nlabel = "train seconds"\n', []),
])
def test_checker_finds_a_planted_literal(tmp_path, source, expected):
    """`literal_names` names the line of a planted schema name, and only that (``__all__`` and prose pass)."""
    planted = tmp_path / "planted.py"
    planted.write_text(source)
    assert literal_names(planted) == expected


def test_schema_defines_information_once():
    """schema.py assigns each of its names once (INFORMATION was once defined twice)."""
    tree = ast.parse(SCHEMA_FILE.read_text(encoding="utf-8"))
    assigned = [t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets
                if isinstance(t, ast.Name)]
    assigned += [e.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets
                 if isinstance(t, ast.Tuple) for e in t.elts]
    assert sorted({n for n in assigned if assigned.count(n) > 1}) == []


def test_kernel_record_rows_follow_the_schema_record():
    """The training kernel's R_* row indices are the positions of the schema's per-episode fields."""
    rows = {"episode": episode.R_EPISODE, "steps": episode.R_STEPS, "return": episode.R_RETURN,
            "epsilon": episode.R_EPSILON, "learning_rate": episode.R_LR, "q_updates": episode.R_Q_UPDATES,
            "planning_updates": episode.R_PLANNING, "greedy_path_length": episode.R_GREEDY,
            "reached_goal": episode.R_REACHED, "share_set_size": episode.R_SHARE_SIZE,
            "share_set_length": episode.R_SHARE_LENGTH, "subtargets": episode.R_SUBTARGETS}
    assert {name: schema.RECORD_FIELDS.index(name) for name in schema.RECORD_FIELDS} == rows


def test_record_fields_series_and_int_fields_derive_from_one_table():
    """RECORD_FIELDS (also as qpp.learn's), SERIES and INT_RECORD_FIELDS are read off `schema.RECORD`."""
    assert RECORD_FIELDS is schema.RECORD_FIELDS
    assert schema.SERIES == tuple(f for f in schema.RECORD_FIELDS if f not in ("episode", "reached_goal"))
    assert schema.INT_RECORD_FIELDS == FIELDS - {"return", "epsilon", "learning_rate"}


def test_schema_criteria_are_the_learners():
    """The criteria whose e* the schema names are those `qpp.learn.convergence` judges."""
    assert schema.CRITERIA == convergence.CRITERIA
    assert {schema.e_star_metric(c) for c in convergence.CRITERIA} <= METRICS
