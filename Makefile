# qpp: `make reproduce` reruns the paper (Tables 1-4 and the report); `make test` runs the test suite.
# Both create .venv on first use, so a fresh clone needs only Python 3.11, pip and git.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
export MLFLOW_DISABLE_TELEMETRY := true

.PHONY: install reproduce study study-full report test test-slow test-all mutants bench mlflow-ui mlflow-server mlflow-server-pg mlflow-server-pg-stop cluster-up cluster-down clean-cache clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	@# setuptools' "Editable installation" notice box (an information, not a problem) is left out
	PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet -e '.[test,postgres]'
	touch $@

install: $(VENV)/.installed

reproduce: install  ## Tables 1-4 (50 seeds each, parallel workers) into the embedded store, then the report
	$(BIN)/python -m pipelines.reproduce

study: install  ## the committed report's experiments but those of study-full (resumable: finished runs are skipped), then the report
	$(BIN)/python -m pipelines.reproduce --all

study-full: install  ## make study, then the tuning (conf/algorithm/tuned_*.yaml), experiments scaling and scaling_kinds (maps up to 256 x 256), transplant and tuned, then the report
	$(BIN)/python -m pipelines.reproduce --full

report: install  ## regenerate reports/ from the runs in the store (refuses to lose sections: FORCE=1 replaces anyway)
	$(BIN)/python -m pipelines.report report.out=reports $(if $(FORCE),report.force=true)

test: install  ## the fast suite (slow tests are marked and skipped)
	$(BIN)/python -m pytest -q

test-slow: install  ## only the slow tests
	$(BIN)/python -m pytest -q -m slow

test-all: install
	$(BIN)/python -m pytest -q -m "slow or not slow"

MUTANT_JOBS ?= 1
mutants: install  ## apply each curated semantic mutant alone, run its fast tests then the golden records, print both kill rates (MUTANT_JOBS=2: two at a time, on copies; NO_GOLDEN=1: without the golden records)
	$(BIN)/python tests/mutants.py --jobs $(MUTANT_JOBS) $(if $(NO_GOLDEN),--no-golden)

bench: install  ## the quick benchmarks of benchmarks/ (kernel, presets, share-set, per-run cost), each prints its figures
	$(BIN)/python benchmarks/kernel.py
	$(BIN)/python benchmarks/presets.py
	$(BIN)/python benchmarks/share_set.py
	$(BIN)/python benchmarks/pipeline.py --runs 20

HOST ?= 127.0.0.1
PORT ?= 5000

mlflow-ui: install  ## browse the embedded store at http://$(HOST):$(PORT); prints each experiment's runs-table URL
	$(BIN)/python -m pipelines.ui --host $(HOST) --port $(PORT) --store sqlite:///$(CURDIR)/mlflow.db

mlflow-server: install  ## a tracking server on 127.0.0.1:5000 for sweeps with tracking=server
	$(BIN)/mlflow server --host 127.0.0.1 --port 5000 --backend-store-uri sqlite:///$(CURDIR)/mlflow-server.db \
		--artifacts-destination $(CURDIR)/mlartifacts-server

mlflow-server-pg: install  ## an MLflow server on 127.0.0.1:5001 backed by PostgreSQL in pgserver/ (prints the URI)
	$(BIN)/python -m pipelines.pg_server start --dir $(CURDIR)/pgserver

mlflow-server-pg-stop:  ## stop the servers of mlflow-server-pg
	$(BIN)/python -m pipelines.pg_server stop --dir $(CURDIR)/pgserver

cluster-up: install  ## a single-node SLURM cluster in cluster/ and the server of mlflow-server-pg (prints SLURM_CONF to export)
	$(BIN)/python -m pipelines.cluster up --dir $(CURDIR)/cluster --server-dir $(CURDIR)/pgserver

cluster-down:  ## cancel the cluster's jobs, stop its daemons and the MLflow server (no daemon is left)
	$(BIN)/python -m pipelines.cluster down --dir $(CURDIR)/cluster --server-dir $(CURDIR)/pgserver

clean-cache:  ## drop numba's compiled-kernel cache (it does not track edits of imported kernels)
	find qpp -name '*.nbi' -delete -o -name '*.nbc' -delete -o -name 'qpp-kernels.warm' -delete

clean: clean-cache
	rm -rf $(VENV) outputs multirun
