"""`umis console`: the live console of a running graph, a web page on localhost (001 §8).

core: the scope's buffer, the signals, goals and statuses, without ROS; ros_side: the
console's node on a thread; page: the NiceGUI page and its server.
"""
