"""The ``canrig`` command: one module per subcommand (cantools style)."""
