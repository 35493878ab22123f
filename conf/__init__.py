"""qpp's Hydra configs. This folder is installed as the package ``pipelines.conf`` (pyproject.toml), so that an
installed qpp finds them with ``pkg://pipelines.conf`` (`pipelines.cli.config_path`); Hydra needs this file to
take a package as a config source. Nothing to import."""
