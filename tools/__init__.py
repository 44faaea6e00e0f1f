"""Tools that may join the plant and the offboard side in one process: simulation, benchmarks."""
