"""Hardware I/O of the real car: the external mapper bridge (TCP, nav_msgs-like JSON) and fakes of it."""
