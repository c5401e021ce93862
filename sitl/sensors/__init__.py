"""Simulated sensors: IMU, magnetometer, barometer, GPS receiver (one module each), seeded noise, the suite."""
