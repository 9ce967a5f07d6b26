"""Grip-state determination: R_n, W_n, classification, visual odometry (not yet built)."""
