"""The re-layout's proof: every preset's runs on env1, on a Moving AI map (8 moves), the transfer path
and the alternative readings are bit-identical to the records generated from main just before the re-layout
(tests/data/golden.json, by ``python tests/golden.py --write``): params, every metric's full history, Q tables
and episode records."""

from __future__ import annotations

import json

import golden


def test_every_preset_gives_the_recorded_runs_bit_for_bit() -> None:
    expected = json.loads(golden.RECORD.read_text())
    presets = golden.recorded_presets(expected)
    assert len(expected) == 33 and set(presets) == {k.split("/")[1] for k in expected}  # every recorded one still exists
    actual = golden.record(presets)
    assert golden.differences(expected, actual) == []


def test_the_comparison_names_a_changed_metric_value_and_a_changed_q_table() -> None:
    expected = json.loads(golden.RECORD.read_text())
    name = "golden_env1/q/env1/0"
    changed = json.loads(json.dumps(expected))
    changed[name]["metrics"]["episodes_to_convergence"][0][1] += 1
    changed[name]["files"]["q_table.npy"] = "0" * 64
    del changed["golden_env1/sq/env1/0"]
    assert golden.differences(expected, changed) == [
        "golden_env1/q/env1/0: metric episodes_to_convergence differs",
        "golden_env1/q/env1/0: file q_table.npy differs",
        "golden_env1/sq/env1/0: missing"]


def test_a_config_key_added_since_the_record_counts_only_away_from_its_default() -> None:
    """A key of golden.ADDED_PARAMS missing from the record is no difference at its default (the new switch off),
    and a difference at any other value."""
    key, default = next(iter(golden.ADDED_PARAMS.items()))
    expected = {"run": {"params": {}, "metrics": {}, "files": {}}}
    assert golden.differences(expected, {"run": {"params": {key: default}, "metrics": {}, "files": {}}}) == []
    assert golden.differences(expected, {"run": {"params": {key: "other"}, "metrics": {}, "files": {}}}) == [
        f"run: param {key}: None -> 'other'"]
