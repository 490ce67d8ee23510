"""A law and a reference registered with canrig by entry point (see pyproject.toml)."""
