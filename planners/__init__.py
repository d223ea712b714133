"""insactor.planners: the instruction-driven diffusion planner (corpus, text encoder, denoiser training, ONNX sampler)."""
