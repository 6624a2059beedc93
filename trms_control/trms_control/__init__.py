"""trms_control: IOPID and FOPID controllers for the TRMS (controller law, fractional operators, metrics).

The core modules import no rclpy; nodes live in :mod:`trms_control.nodes`.
"""
