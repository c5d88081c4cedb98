"""The drives: what an action entry commands at each wheel (a torque, a voltage, a speed setpoint), with their
compiled parts."""
