"""The built-in musclebench plugins.

Each module here is registered through the entry-point group ``musclebench.plugins`` in
musclebench's own ``pyproject.toml``, exactly as a third-party plugin would be.
"""
