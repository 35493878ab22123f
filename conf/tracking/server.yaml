# A shared MLflow tracking server (start one with `make mlflow-server`, or your cluster's).
uri: http://127.0.0.1:5000
experiment: null
artifacts: null
