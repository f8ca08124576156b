"""The plant's one stepping function and what it is built from: the compiled kernels, the packed
parameter vector, command validation and body kinematics. Below control and safety, which use it; the
loops that drive it (offline simulation, the plant node's logic) live in :mod:`sava_ros.sim`."""
