"""Bus emulators for tests and dry runs: a Dynamixel chain on a pty, MIT CAN motors on a virtual bus."""
