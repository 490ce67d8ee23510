"""canrig's tools: the ``canrig`` command and what it needs to run firmware and rig together.

Only ``tools`` may import both ``firmware_py`` and ``rig_sim``.
"""
