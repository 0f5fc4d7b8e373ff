"""The ``huma`` command line: one thin module per command group (``main`` holds the parser).

Each module parses its flags, builds the library's typed configs and calls the library; none
holds logic of its own. ``python -m huma.cli`` is the same as ``huma``.
"""
