"""List what a run can be made of: the presets, experiments, maps and readings of conf/, each with its description.

    python -m pipelines.list                 # every group
    python -m pipelines.list experiment map  # some groups

A config's description is its first comment line (after Hydra's ``# @package`` line); every config of these
groups has one (tests/test_list.py checks), so adding a config means writing its one-line description first.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from pipelines import cli as shell

GROUPS = {
    "algorithm": "presets (algorithm=NAME)",
    "experiment": "experiments (-m experiment=NAME)",
    "map": "maps (map=NAME)",
    "reading": "readings (reading=NAME)",
}
"""The groups listed, in order: conf/<group>/ and what the listing calls them."""


def description(path: Path) -> str:
    """A config file's description: its first comment line that is not Hydra's ``# @package`` header ('' if none)."""
    for line in path.read_text().splitlines():
        text = line.strip()
        if not text.startswith("#"):
            if text:
                break
            continue
        body = text.lstrip("#").strip()
        if body and not body.startswith("@package"):
            return body
    return ""


def configs(conf_dir: Path, group: str) -> list[tuple[str, str]]:
    """(name, description) of every config of conf/<group>/, by name."""
    return [(p.stem, description(p)) for p in sorted((conf_dir / group).glob("*.yaml"))]


def listing(conf_dir: Path, groups: Sequence[str]) -> str:
    """The text `main` prints: each group's heading, then one line per config: its name and description."""
    out = []
    for group in groups:
        found = configs(conf_dir, group)
        width = max((len(n) for n, _ in found), default=0)
        out.append(f"{GROUPS[group]}:")
        out += [f"  {name:<{width}}  {text}".rstrip() for name, text in found]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipelines.list``: print the listing; an unknown group is one ``error:`` line, exit status 2."""
    return shell.run(lambda: _print(argv))


def _print(argv: Sequence[str] | None) -> int:
    names = {"preset": "algorithm", "presets": "algorithm", "experiments": "experiment", "maps": "map",
             "readings": "reading"}
    parser = argparse.ArgumentParser(prog="python -m pipelines.list", description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="*", metavar="GROUP",
                        help="algorithm (or presets), experiment, map, reading; default: all")
    args = parser.parse_args(argv)
    groups = [names.get(g, g) for g in args.groups] or list(GROUPS)
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        parser.exit(2, f"error: no such group: {', '.join(unknown)} (groups: {', '.join(GROUPS)})\n")
    print(listing(shell.conf_dir(), groups), end="")
    return 0


if __name__ == "__main__":
    shell.main_block(main)
