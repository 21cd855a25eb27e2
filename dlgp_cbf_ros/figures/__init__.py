"""Figure scripts; each writes PNG files and can be run with ``python -m``."""
