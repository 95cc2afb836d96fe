"""stewart_control: the controller node and the ROS-side conventions shared by the suite's nodes."""
