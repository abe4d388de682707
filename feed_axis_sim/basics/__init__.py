"""The ground floor: what every room of the package uses (the timebase, the records that
flow between the stages, the ROS YAML dialect). It imports nothing of the package but
:mod:`feed_axis_sim.typing`."""
