"""MIT-mode CAN motors (Mini Cheetah / CubeMars AK / Damiao / Robstride style) over python-can."""
