"""tire_terrain_ros: tyre-terrain contact forces from the planar spoke model.

Layers (imports point one way):
  model/  pure NumPy physics: parameters, spoke state and step, steady state, effects
  ros/    the ROS 2 node, message conversion, MCAP recording and replay
  tools/  fitting, diagnosis, reports, benchmarks; cli.py dispatches to them
"""

__version__ = "0.1.0"
