"""The mission sequence and the control loop, one vehicle lifecycle per aircraft, one run end to
end, starting the fakes."""
