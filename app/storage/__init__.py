"""Storage: the database engine and sessions, the models, migrations."""
