"""MAVLink adapters of the vehicle: the only sitl modules that import pymavlink."""
