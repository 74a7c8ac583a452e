"""Child process for test_dds: publish COUNT SensorBlocks once a subscriber has matched.

Usage: python sensor_block_publisher.py TOPIC COUNT
Exits 0 after publishing, 3 if no subscriber matched within 30 s.
"""
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from s2l_msgs.msg import SensorBlock


def main():
    topic, count = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("s2l_test_block_publisher")
    qos = QoSProfile(depth=count, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(SensorBlock, topic, qos)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0:  # discovery, not a fixed sleep
        if time.monotonic() > deadline:
            print("no subscriber matched", file=sys.stderr)
            sys.exit(3)
        rclpy.spin_once(node, timeout_sec=0.05)
    channels = [f"gauge_{i}" for i in range(12)]
    for k in range(count):
        msg = SensorBlock(channel_names=channels, sample_rate_hz=1000.0, num_samples=20,
                          first_sample_index=20 * k, unit="V")
        msg.data = [float(20 * k + s) + c / 100.0 for s in range(20) for c in range(12)]
        pub.publish(msg)
    # Keep the publisher alive until the reliable samples are acknowledged by the reader.
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
