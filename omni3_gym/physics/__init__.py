"""The compiled physics: the stepper of the constrained dynamics, its friction laws and contacts, and the
simulator that steps batches of robots with it."""
