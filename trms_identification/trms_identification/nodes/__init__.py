"""rclpy nodes of trms_identification: the recorder and the player."""
