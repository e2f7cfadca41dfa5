"""Subcommands of the ``flapjax`` CLI (see :mod:`flapjax.cli`)."""
