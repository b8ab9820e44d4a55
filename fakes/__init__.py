"""Fake ArduPlane-like autopilots over MAVLink/UDP, standing in for ArduPlane SITL."""
