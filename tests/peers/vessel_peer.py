#!/usr/bin/python3
"""An independent peer for usv_node (rospy): fake GNSS and IMU, a reference
ahead of the boat, and a record of what the node sends back. Prints one JSON
object on stdout.

usage: vessel_peer.py NS NORTH_M DRIVE_S AFTER_S [LEFT_TOPIC]
"""
import json
import math
import sys
import threading
import time

import rospy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float32

NS, NORTH, DRIVE, AFTER = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
LEFT = sys.argv[5] if len(sys.argv) > 5 else "wamv/thrusters/left_thrust_cmd"
LAT0, LON0 = -33.724223, 150.679736
R_EARTH = 6378137.0


def ns(t):
    return t if t.startswith("/") else (NS.rstrip("/") + "/" + t)


rospy.init_node("vessel_peer", anonymous=True, disable_signals=True)
lock = threading.Lock()
left, right, odoms = [], [], []
rospy.Subscriber(ns(LEFT), Float32, lambda m: (lock.acquire(), left.append((time.time(), m.data)), lock.release()))
rospy.Subscriber(ns("wamv/thrusters/right_thrust_cmd"), Float32,
                 lambda m: (lock.acquire(), right.append((time.time(), m.data)), lock.release()))
rospy.Subscriber(ns("tether_team/usv/odom"), Odometry,
                 lambda m: (lock.acquire(), odoms.append((m.header.frame_id, m.pose.pose.position.x,
                                                          m.pose.pose.position.y)), lock.release()))
gps = rospy.Publisher(ns("wamv/sensors/gps/gps/fix"), NavSatFix, queue_size=10)
imu = rospy.Publisher(ns("wamv/sensors/imu/imu/data"), Imu, queue_size=10)
ref = rospy.Publisher(ns("tether_team/usv/reference"), Path, queue_size=2)

# Wait until the node is connected both ways.
deadline = time.time() + 15
while time.time() < deadline and (gps.get_num_connections() == 0 or ref.get_num_connections() == 0
                                  or imu.get_num_connections() == 0):
    time.sleep(0.05)

# Meridional radius of curvature (WGS-84) at the datum: exact to < 1 mm over 10 m.
E2 = 6.69437999014e-3
M = R_EARTH * (1 - E2) / (1 - E2 * math.sin(math.radians(LAT0)) ** 2) ** 1.5
lat = LAT0 + math.degrees(NORTH / M)
start = time.time()
stop_ref_at = start + DRIVE
end = stop_ref_at + AFTER
k = 0
next_imu = start
while time.time() < end:
    now = time.time()
    if now >= next_imu:
        m = Imu()
        m.header.stamp = rospy.Time.now()
        m.header.frame_id = "wamv/imu_wamv_link"
        m.orientation.w = 1.0  # heading east
        # A live gyro is never exactly still (a frozen IMU repeats itself).
        m.angular_velocity.z = 1e-5 * ((k % 5) - 2)
        m.orientation_covariance = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4]
        m.linear_acceleration.z = 9.81
        imu.publish(m)
        if k % 7 == 0:  # ~15 Hz
            f = NavSatFix()
            f.header.stamp = rospy.Time.now()
            f.status.status = NavSatStatus.STATUS_FIX
            f.latitude, f.longitude, f.altitude = lat, LON0, 0.0
            f.position_covariance = [0.09, 0, 0, 0, 0.09, 0, 0, 0, 0.25]
            f.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            gps.publish(f)
        if k % 10 == 0 and now < stop_ref_at:  # 10 Hz plan: 1 m/s east, from the boat
            p = Path()
            p.header.stamp = rospy.Time.now()
            p.header.frame_id = "map"
            for i in range(21):
                ps = PoseStamped()
                ps.header.frame_id = "map"
                ps.header.stamp = p.header.stamp + rospy.Duration(0.1 * i)
                ps.pose.position.x = 0.1 * i
                ps.pose.position.y = NORTH
                ps.pose.orientation.w = 1.0
                p.poses.append(ps)
            ref.publish(p)
        k += 1
        next_imu += 0.01
    time.sleep(max(0.0, next_imu - time.time()))

with lock:
    win = [(t, v) for t, v in left if start + 1.0 <= t <= stop_ref_at]
    rate = (len(win) - 1) / (win[-1][0] - win[0][0]) if len(win) > 1 else 0.0
    drive_l = [v for t, v in left if start + 1.0 <= t <= stop_ref_at]
    drive_r = [v for t, v in right if start + 1.0 <= t <= stop_ref_at]
    zero_l = [t for t, v in left if t > stop_ref_at and v == 0.0]
    zero_r = [t for t, v in right if t > stop_ref_at and v == 0.0]
    after_l = [v for t, v in left if t > stop_ref_at + 0.6]
    allv = [v for _, v in left + right]
    print(json.dumps({
        "left_count": len(left),
        "right_count": len(right),
        "drive_rate_hz": rate,
        "drive_left_min": min(drive_l) if drive_l else None,
        "drive_right_min": min(drive_r) if drive_r else None,
        "all_min": min(allv) if allv else None,
        "all_max": max(allv) if allv else None,
        "zero_after_stop_s": (max(zero_l[0], zero_r[0]) - stop_ref_at) if zero_l and zero_r else None,
        "after_stop_max_abs": max((abs(v) for v in after_l), default=None),
        "odom": odoms[-1] if odoms else None,
    }))
rospy.signal_shutdown("done")
