"""Output: atomic file writing, tables, figures and reports."""
