"""The live view: the agent's records as Foxglove messages (images, annotations, a 3-D scene,
JSON channels), served on a Foxglove WebSocket server and written into the log."""
