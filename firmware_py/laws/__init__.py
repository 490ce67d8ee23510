"""Control laws: plain objects with explicit state, ``update()``, ``reset()`` and visible terms."""
