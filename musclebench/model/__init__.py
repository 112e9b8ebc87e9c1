"""The physics shared by every combination: element laws, roles, combination, equilibrium."""
