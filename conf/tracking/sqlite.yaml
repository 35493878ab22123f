# The embedded default: an SQLite MLflow store at the project root (mlflow.db), artifacts in mlartifacts/.
uri: null
experiment: null
artifacts: null
