"""Helpers the test folders share, imported by full name (`from tests.support.simboard import ...`)."""
