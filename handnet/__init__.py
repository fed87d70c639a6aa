"""Hand-configuration learning from depth images (thesis chapter 6); numpy, OpenCV, MuJoCo.

Where things are, for the viewport and the "Kinect training" panel:
- sources.py: DepthSource, PngFolderSource, VideoCaptureSource, Recorder (record with label);
  synthetic.py: SyntheticDepthCamera, SyntheticSource (a ray-cast Shadow Hand, shadow_hand.py).
- mesh.py: the depth frame as triangles and the capture cube's corners, for the viewport.
- preprocess.py: CaptureVolume (click: volume_at_click, slider: resized), preprocess().
- labels.py, dataset.py, synthetic_dataset.py: progress labels, data sets and their files.
- mlp.py, training.py (Trainer: step / cancel, progress fraction), delta_rule.py, plots.py.
- gesture.py, live.py: a trained model in one file; LivePredictor -> channel_values().
- jobs.py: what the Kinect training panel drives: the depth feed, the data-set and training
  jobs in the background, the live session routing predictions into a run's channels.
Nothing is imported here, so importing the package stays cheap.
"""
