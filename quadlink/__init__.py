"""What the vehicle process (``plant_sitl``) and the controller process (``offboard``) share
besides the MAVLink library itself, as a vehicle and a ground station do: it imports neither.

Importing the package selects MAVLink 2 for pymavlink (``MAVLINK20`` must be set before
``pymavlink.mavutil`` is first imported, or it speaks MAVLink 1).
"""

import os

os.environ["MAVLINK20"] = "1"
