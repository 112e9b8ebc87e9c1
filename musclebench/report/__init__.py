"""Output of the analyses: figures, model curves and the report files of compare, profile and recover."""
