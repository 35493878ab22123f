"""``python -m pipelines.list``: every preset, experiment, map and reading of conf/ with its one-line description."""

from __future__ import annotations

import pytest

from conftest import CONF_DIR
from pipelines import list as lister


@pytest.mark.parametrize("group", sorted(lister.GROUPS))
def test_every_config_has_a_one_line_description(group):
    """Each config's first comment line (after Hydra's header) says what it is, in at most 120 characters."""
    found = lister.configs(CONF_DIR, group)
    assert found, group
    for name, text in found:
        assert text and len(text) <= 120, (group, name, text)
        assert not text.startswith("python -m"), (group, name, text)  # a description, not a usage line


def test_the_description_is_the_first_comment_line_after_the_package_header(tmp_path):
    cases = {"a.yaml": "# @package _global_\n# What a is.\n# python -m ...\nx: 1\n",
             "b.yaml": "\n# What b is.\n",
             "c.yaml": "x: 1\n# not a description\n",
             "d.yaml": "# @package algorithm\n#\n# What d is.\n"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
    assert {n: lister.description(tmp_path / n) for n in cases} == {"a.yaml": "What a is.", "b.yaml": "What b is.",
                                                                     "c.yaml": "", "d.yaml": "What d is."}


def test_the_listing_names_each_config_with_its_description(capsys):
    assert lister.main(["experiments", "reading"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "experiments (-m experiment=NAME):"
    assert "  table1           Paper Table 1: q vs q_pathnum (switch E) on env1, 50 seeds." in lines
    assert "readings (reading=NAME):" in lines
    names = [line.split()[0] for line in lines if line.startswith("  ")]
    assert names == [p.stem for p in sorted((CONF_DIR / "experiment").glob("*.yaml"))] + \
        [p.stem for p in sorted((CONF_DIR / "reading").glob("*.yaml"))]


def test_an_unknown_group_is_one_line_and_exit_2(capsys):
    assert lister.main(["bogus"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "error: no such group: bogus (groups: algorithm, experiment, map, reading)"]
