"""Model-based controllers and planners that trained policies are compared against."""
