"""The plant: the pure simulator core, its message adapter, the node and the pose tracker."""
