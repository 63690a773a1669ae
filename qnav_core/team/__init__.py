"""A team of drones (issue 28): the team file, the separation ellipsoid, prioritised planning
in space and time, and the team's flight and verdict. Built on the single-drone mission."""
