"""drake-occl: occlusion-aware camera placement and occlusion detection for robot cells.

The package follows the method of "Occlusion Handling for Industrial Robots":
depth cameras rendered by Drake, voxels classified as covered, occluded or out of
sight (Algorithm 1), and camera poses searched by scenario-based NSGA-II.
"""

__version__ = "0.1.0"
