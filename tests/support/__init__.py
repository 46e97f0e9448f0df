"""Helpers shared by the test folders: hand-built scenes and stages that the library does not
ship (a frozen interface, free-flying particles, reference fraction fields, reference
collision integrators).  Importable as ``support.<module>`` (tests/conftest.py puts tests/
on the path)."""
