"""Flight: the rigid-body dynamics, the cascaded controller and the simulation loop. Above world."""
