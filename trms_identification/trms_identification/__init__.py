"""trms_identification: recording, datasets, identification and discrepancy diagnosis of the TRMS.

The core modules import no rclpy; nodes live in :mod:`trms_identification.nodes`.
"""
