"""Built-in series sub-models."""
