"""The package version, written once (read by ``pyproject.toml``, ``filtered_ik.__version__``
and ``filtered-ik --version``)."""

__version__ = "0.3.0"
