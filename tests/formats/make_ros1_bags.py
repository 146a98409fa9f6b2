#!/usr/bin/python3
"""Writes small ROS 1 bags with ROS's own rosbag library (Debian's python3-rosbag), independent of
OmniKit's code, for the bag reader's tests: two cameras (raw mono8 and PNG CompressedImage), IMU,
PoseStamped, Odometry and tf, in uncompressed, bz2 and lz4 chunks, and a copy cut off mid-chunk.
A manifest (JSON) says what was written, so the test compares against it.

usage: make_ros1_bags.py OUT_DIR
"""
import json
import os
import struct
import sys
import zlib

import rosbag
import rospy
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CompressedImage, Image, Imu
from tf2_msgs.msg import TFMessage

W, H = 64, 48
FRAMES = 20
MISSING = 7  # cam1 has no image in frame 7.
T0 = 1600000000.25


def png(pixels):
    """A grayscale 8-bit PNG from rows of bytes (zlib, no filter)."""
    raw = b"".join(b"\x00" + bytes(r) for r in pixels)
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def pattern(frame, cam):
    return [[(x * 3 + y * 5 + frame * 7 + cam * 11) % 256 for x in range(W)] for y in range(H)]


def stamp(t):
    return rospy.Time.from_sec(0) + rospy.Duration(int(t), int(round((t - int(t)) * 1e9)))


def write(path, compression):
    m = {"imu": [], "poses": [], "frames": FRAMES, "missing": MISSING, "counts": {}}
    def count(topic):
        m["counts"][topic] = m["counts"].get(topic, 0) + 1
    with rosbag.Bag(path, "w", compression=compression, chunk_threshold=8192) as bag:
        msgs = []
        for k in range(FRAMES):
            t = T0 + 0.05 * k
            img = Image()
            img.header.stamp = stamp(t)
            img.header.frame_id = "cam0"
            img.height, img.width, img.encoding, img.step = H, W, "mono8", W
            img.data = bytes(sum(pattern(k, 0), []))
            msgs.append(("/cam0/image_raw", img, t + 0.003))
            if k != MISSING:
                ci = CompressedImage()
                ci.header.stamp = stamp(t + 0.001)  # Software-synced: 1 ms after cam0.
                ci.format = "mono8; png compressed"
                ci.data = png(pattern(k, 1))
                msgs.append(("/cam1/image_raw/compressed", ci, t + 0.004))
        for k in range(int(FRAMES * 0.05 * 200)):
            t = T0 - 0.1 + k / 200.0
            imu = Imu()
            imu.header.stamp = stamp(t)
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = 0.01 * k, -0.02, 0.5
            imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = 0.1, 0.2 * (k % 3), 9.81
            msgs.append(("/imu0", imu, t + 0.0005))
            m["imu"].append([imu.header.stamp.to_nsec(), 0.01 * k, -0.02, 0.5, 0.1, 0.2 * (k % 3), 9.81])
        for k in range(int(FRAMES * 0.05 * 100)):
            t = T0 + k / 100.0
            p = PoseStamped()
            p.header.stamp = stamp(t)
            p.header.frame_id = "world"
            p.pose.position.x, p.pose.position.y, p.pose.position.z = 0.1 * k, 1.0, -0.5
            p.pose.orientation.w = 1.0
            msgs.append(("/mocap/pose", p, t + 0.03))  # Motion capture arrives 30 ms late.
            m["poses"].append([p.header.stamp.to_nsec(), 0.1 * k, 1.0, -0.5])
            if k % 2 == 0:
                o = Odometry()
                o.header = p.header
                o.child_frame_id = "base_link"
                o.pose.pose = p.pose
                msgs.append(("/odom", o, t + 0.03))
                tf = TransformStamped()
                tf.header = p.header
                tf.header.frame_id = "map"
                tf.child_frame_id = "base_link"
                tf.transform.translation.x, tf.transform.translation.y = 0.1 * k, 1.0
                tf.transform.translation.z = -0.5
                tf.transform.rotation.w = 1.0
                other = TransformStamped()
                other.header = tf.header
                other.child_frame_id = "camera"
                other.transform.rotation.w = 1.0
                msgs.append(("/tf", TFMessage(transforms=[other, tf]), t + 0.03))
        for topic, msg, t in sorted(msgs, key=lambda e: e[2]):
            bag.write(topic, msg, stamp(t))
            count(topic)
    return m


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    manifest = {}
    for c in ("none", "bz2", "lz4"):
        manifest[c] = write(os.path.join(out, "flight_%s.bag" % c), c)
    data = open(os.path.join(out, "flight_lz4.bag"), "rb").read()
    with open(os.path.join(out, "cut.bag"), "wb") as f:  # A recording cut off mid-chunk.
        f.write(data[: int(len(data) * 0.6)])
    with open(os.path.join(out, "manifest.json"), "w") as f:
        json.dump(manifest, f)


if __name__ == "__main__":
    main()
