"""What the vehicle process (``plant_sitl``) and the controller process (``offboard``) share
besides the MAVLink library itself, as a vehicle and a ground station do: it imports neither."""
