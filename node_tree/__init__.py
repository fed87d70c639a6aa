"""The motion network (Time-dependent DAG) engine; pure Python and numpy."""
