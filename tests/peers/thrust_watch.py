#!/usr/bin/env python3
"""Watches the vessel's thrust commands for DURATION s; prints one JSON
line: how many were non-zero and the last of each side.

usage: thrust_watch.py DURATION
"""
import json
import sys

import rospy
from std_msgs.msg import Float32

rospy.init_node("thrust_watch", anonymous=True, disable_signals=True)
seen = {"nonzero": 0, "last_left": None, "last_right": None}


def note(side):
    def cb(m):
        seen["last_" + side] = m.data
        if m.data != 0.0:
            seen["nonzero"] += 1
    return cb


rospy.Subscriber("/wamv/thrusters/left_thrust_cmd", Float32, note("left"))
rospy.Subscriber("/wamv/thrusters/right_thrust_cmd", Float32, note("right"))
rospy.sleep(float(sys.argv[1]))
print(json.dumps(seen))
