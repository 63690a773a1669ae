"""The world: map files, exact box geometry and its broad phase, the inflated free spaces, the
margins, and the classification of starts and goals. Above base and vehicles only."""
