#!/usr/bin/python3
"""Stores the messages write_ros2_bag.mjs serialized (rows.json) in rosbag2's sqlite3 layout
(tables topics and messages, as rosbag2_storage_default_plugins creates them), with Python's own
sqlite3: the .db3 of a ROS 2 bag.   usage: write_ros2_db3.py OUT_DIR"""
import base64
import json
import sqlite3
import sys

out = sys.argv[1]
data = json.load(open(out + "/rows.json"))
db = sqlite3.connect(out + "/bag_db3/bag_db3_0.db3")
db.execute("CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL)")
db.execute("INSERT INTO schema VALUES (3, 'humble')")
db.execute("CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL)")
db.execute("CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
           "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL)")
db.execute("CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, data BLOB NOT NULL)")
db.execute("CREATE INDEX timestamp_idx ON messages (timestamp ASC)")
ids = {}
for topic, type_, t, b64 in data["rows"]:
    if topic not in ids:
        ids[topic] = len(ids) + 1
        db.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')", (ids[topic], topic, type_))
    db.execute("INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)", (ids[topic], int(t), base64.b64decode(b64)))
db.commit()
db.close()
