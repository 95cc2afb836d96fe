"""The demand: motion profiles, their message adapter and the trajectory node."""
