"""What every network shares: the task interface and registry (task), the torchrun process group
(distributed), the resumable training loop (trainer), the ONNX export pieces (onnx_io) and the
training throughput benchmark (bench_throughput)."""
