"""Bags: the rosbag2 MCAP store (write, read, recover, compare), the recorder and replay nodes."""
