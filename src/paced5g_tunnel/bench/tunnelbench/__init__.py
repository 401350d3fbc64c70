"""The pieces of bench_tunnel.py, by concern (see its docstring)."""
