"""sitl: one simulated PX4-style quadrotor (model eq (5), attitude control eqs (36)-(44), MAVLink links)."""
