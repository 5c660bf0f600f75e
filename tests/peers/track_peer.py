#!/usr/bin/python3
"""Measures tracking through ROS alone: the commander's object reference
against the simulator's ground truth, matched by stamp. Ends when the
references stop for 3 s after the first, or after TIMEOUT_S. Prints JSON.

usage: track_peer.py TIMEOUT_S
"""
import bisect
import json
import math
import sys
import threading
import time

import rospy
from geometry_msgs.msg import PointStamped, PoseStamped

TIMEOUT = float(sys.argv[1])
rospy.init_node("track_peer", anonymous=True, disable_signals=True)
lock = threading.Lock()
refs, truth = [], []
last_ref = [None]


def on_ref(m):
    with lock:
        refs.append((m.header.stamp.to_sec(), m.pose.position.x, m.pose.position.y))
        last_ref[0] = time.time()


def on_truth(m):
    with lock:
        truth.append((m.header.stamp.to_sec(), m.point.x, m.point.y))


rospy.Subscriber("tether_team/object/reference", PoseStamped, on_ref)
rospy.Subscriber("tether_team/sim/truth/object", PointStamped, on_truth)
start = time.time()
while time.time() - start < TIMEOUT:
    time.sleep(0.2)
    with lock:
        if last_ref[0] is not None and time.time() - last_ref[0] > 3.0:
            break

with lock:
    ts = [t for t, _, _ in truth]
    d = []
    series = []
    for t, x, y in refs:
        i = bisect.bisect_left(ts, t)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(truth) and (best is None or abs(truth[j][0] - t) < abs(truth[best][0] - t)):
                best = j
        if best is not None and abs(truth[best][0] - t) < 0.1:
            # Move the truth sample to the reference's stamp along its velocity.
            tx, ty = truth[best][1], truth[best][2]
            if 0 < best < len(truth) - 1:
                a, b = truth[best - 1], truth[best + 1]
                dt = b[0] - a[0]
                if dt > 0:
                    tx += (b[1] - a[1]) / dt * (t - truth[best][0])
                    ty += (b[2] - a[2]) / dt * (t - truth[best][0])
            d.append(math.hypot(tx - x, ty - y))
            series.append((t, x, y, tx, ty))
    print(json.dumps({
        "references": len(refs),
        "truth": len(truth),
        "matched": len(d),
        "mean_distance_m": sum(d) / len(d) if d else None,
        "max_distance_m": max(d) if d else None,
        "duration_s": (refs[-1][0] - refs[0][0]) if refs else 0.0,
        "finished": last_ref[0] is not None and time.time() - last_ref[0] > 3.0,
    }))
if len(sys.argv) > 2:
    with open(sys.argv[2], "w") as f:
        for row in series:
            f.write(",".join("%.3f" % v for v in row) + "\n")
rospy.signal_shutdown("done")
