"""ROS 2 on rmw_zenoh's wire: the swarm's topics for ROS 2 tools, Twist drives, a ROS 2 body.

rmw_zenoh (ros2/rmw_zenoh, the Zenoh middleware ROS 2 ships from Jazzy on) makes every ROS 2
node a Zenoh session, so a process that speaks Zenoh can be a ROS 2 participant without a
ROS 2 installation: it writes the keys, liveliness tokens, CDR payloads and attachments
rmw_zenoh writes. docs/ROS2.md says what is published and how to connect a ROS 2 machine.

- :mod:`.wire`: keys, liveliness tokens, QoS chunk, attachment, GIDs (pure).
- :mod:`.cdr`: CDR and REP-2016 type hashes from rosbags' type store (``pip install -e
  ".[ros2]"``).
- :mod:`.messages`: our protocol's messages as ROS 2 messages and back (pure).
- :mod:`.node`: a ROS 2 node on a Zenoh session (its tokens, publishers, subscriptions).
- :mod:`.publisher`: ``python -m antnav.ros2.publisher``, a listener that republishes a run.
- :mod:`.drive`: ``python -m antnav.ros2.drive``, robots that take ``cmd_vel``.
"""
