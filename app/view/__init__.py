"""The live view: the agent's records as Foxglove messages (images, annotations, a 3-D scene,
JSON channels), served on a Foxglove WebSocket server and written into the log."""

DEFAULT_HOST = "127.0.0.1"  # loopback: the view is not reachable from other machines
DEFAULT_PORT = 8765  # Foxglove's own default
