"""Hardware abstraction layer: one interface (interface.py) over the MuJoCo, Dynamixel and CAN
backends, the bus emulators that MuJoCo can drive, and the safety layer (see docs/hal.md)."""
