"""What the policy observes: the sensors (noise, encoders and gyro, odometry), the delay rings of actions and
observations, and the range sensor."""
