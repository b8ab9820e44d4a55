"""Replaying telemetry logs: the robust tlog reader, the replayer, re-streaming as live MAVLink."""
