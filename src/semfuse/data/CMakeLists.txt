# The sensor-data model: calibration, scans, camera frames, ground truth, the Source and model
# interfaces. Header-only.
semfuse_module(data DEPS semfuse::core opencv_core)
