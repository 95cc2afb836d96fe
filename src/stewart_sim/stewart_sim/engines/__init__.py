"""Engines that run a scenario: the run description, DDS processes, in-process, offline loop."""
