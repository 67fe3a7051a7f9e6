# MLflow tracking. uri null: sqlite:///<launch folder>/mlflow.db (an absolute path, resolved once).
backend: mlflow
uri: null
experiment: explorekit
