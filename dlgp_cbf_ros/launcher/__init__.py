"""The launcher behind ``python -m dlgp_cbf_ros.launch_all`` (its CLI), by concern."""
