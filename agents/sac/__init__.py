"""The SAC agent: TorchRL's Soft Actor-Critic on the helicopter (config and presets, training, replay,
checkpoints, the training's evaluator, compiled losses, ONNX export, Optuna tuning, the policy file).

Importing this package imports nothing heavy; each module imports torch where it needs it."""
