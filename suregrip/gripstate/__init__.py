"""Grip-state determination (paper 001): R_n, W_n and velocities from pose streams."""
