"""The arm in a browser: `manip-design view` (a viser page) and what it draws.

`state` computes what the page shows, without a server or ROS: the bodies of both chains at
each sample of the demo path, the torques, the criterion's numbers, the playback clock.
`server` draws it with viser; `follow` (rclpy, imported only by `--follow`) feeds it the
joint states and designs of a running suite.
"""
