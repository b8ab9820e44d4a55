"""The pure law and its state: seeking, the controller, field and sensor models. No I/O."""
