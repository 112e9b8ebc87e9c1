"""Built-in activation sub-models."""
