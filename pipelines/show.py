"""Draw a logged run's pictures, ``path.png`` and ``q_values.png``, from its ``q_table.npy``, and log them to it.

    python -m pipelines.show RUN_ID                          # the embedded store
    python -m pipelines.show RUN_ID --store sqlite:////abs/mlflow.db
    python -m pipelines.show RUN_ID --store http://127.0.0.1:5000

The first seed of each variant and map draws them when it runs (``tracking.figures=first``); this draws them
for any other run (`qpp.run.pictures`). The run's page in the MLflow UI then shows them under Artifacts. An
unknown run id, a run without a Q table, or a store that is not there or does not answer is one ``error:`` line
and exit status 2 (`pipelines.cli.run`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from pipelines import cli as shell


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipelines.show``: `draw`, a user's mistake one ``error:`` line and exit status 2."""
    return shell.run(lambda: draw(argv))


def draw(argv: Sequence[str] | None = None) -> int:
    """Draw and log the pictures of the run the command line names; print what was logged."""
    from qpp.run.pictures import show

    parser = argparse.ArgumentParser(prog="python -m pipelines.show", description=__doc__.splitlines()[0])
    parser.add_argument("run_id", help="the MLflow run id (the run page's Run ID)")
    parser.add_argument("--store", default=None, help="tracking URI (default: the embedded store)")
    args = parser.parse_args(argv)
    run, names = show(args.run_id, args.store)
    print(f"{', '.join(names)} logged to run {run.info.run_id} ({run.info.run_name})")
    return 0


if __name__ == "__main__":
    shell.main_block(main)
