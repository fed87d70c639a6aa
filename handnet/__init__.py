"""Hand-configuration learning from depth images; pure Python, numpy, OpenCV, MuJoCo."""
