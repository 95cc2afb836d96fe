"""stewart_control: the controller core, its message adapter and its node."""
