"""A body bridge: plays the body's side of the protocol for one robot, over a hardware driver.

Put a real robot's driver behind :class:`antnav.bridge.driver.Driver` and the robot's brain
(``python -m antnav.robot``) runs unchanged against it. ``antnav/bridge/simulated.py`` is a
stand-in for a real robot: a kinematic model behind a serial-like line interface. See docs/HIL.md.
"""
