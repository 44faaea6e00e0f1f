"""Offboard side: trajectories, missions, the paper's controller and (later) the MAVLink link."""
