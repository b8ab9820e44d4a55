"""MAVLink only: endpoints, codec, vehicle state and clock, commands, turns, the tlog writer, and
the protocol rules the station and replay share. Knows nothing of the control law."""
