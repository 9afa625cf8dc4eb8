"""Paper scenarios and demos, built from the public API."""
