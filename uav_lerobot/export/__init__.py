"""Export a trained policy for onboard flight: one ONNX file that needs neither PyTorch nor
LeRobot (``uav-export``), and its onnxruntime actor."""
