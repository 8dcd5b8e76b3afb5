"""Control and evaluation, torch-free: the controllers, the evaluation harness and its metrics, the robustness
benchmark and the claims; the SAC agent (torch, TorchRL) is the subpackage `agents.sac`, imported only where a
policy is trained or flown."""
