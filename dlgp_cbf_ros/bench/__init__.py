"""Benchmark scripts (``python -m dlgp_cbf_ros.bench.<name>``): they measure, tests assert."""
