"""The DuckDB results warehouse (`results.duckdb`): connections, schema migrations and atomic writers."""
