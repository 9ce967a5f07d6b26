"""The simulated world: scenes of holds on a wall, a D435i-like depth camera, exact ground truth."""
