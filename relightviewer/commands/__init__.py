"""One module per subcommand; see :mod:`relightviewer.cli` for the protocol."""
