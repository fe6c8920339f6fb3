"""The ROS 2 ecosystem: messages, MCAP recording, bag reading, URDF export, for the apps and the
CLI (the algorithms never import it; it may import any layer below it)."""
