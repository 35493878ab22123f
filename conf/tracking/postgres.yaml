# The cluster-grade store: an MLflow tracking server backed by PostgreSQL. Start one in pgserver/ with
# `make mlflow-server-pg` (python -m pipelines.pg_server start); on a cluster, give the head node's address.
uri: http://127.0.0.1:5001
experiment: null
artifacts: null
