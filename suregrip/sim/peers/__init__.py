"""Peers that speak the real wire protocols of the bench's devices, for tests and hardware-free demos.

Each one sits on the far side of a pty pair (serial devices) or a 127.0.0.1 socket (Modbus TCP),
so the real drivers talk to it through the real client libraries, byte for byte.
"""
