"""The robot as data: the variable table's names and defaults as scenarios, the trajectory
of a run, rotations, the robot population of the campaigns and the generated equations."""
