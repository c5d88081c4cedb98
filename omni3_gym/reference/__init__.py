"""NumPy and closed-form references of the model, which the compiled physics is tested against: kinematics
(eq. 2.1-2.7), the Rosenberg dynamics (theorem 2.1, eq. 2.8-2.15) and the Newton-Euler cross-check."""
