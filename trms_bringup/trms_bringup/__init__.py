"""trms_bringup: starts the TRMS node graph as separate processes and runs the demo experiment."""
