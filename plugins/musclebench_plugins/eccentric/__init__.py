"""Built-in eccentric sub-models."""
