"""Device I/O: cameras, gauges, servos, limbs, and the files that stand in for them."""
