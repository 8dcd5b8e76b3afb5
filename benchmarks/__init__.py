"""heli-mj's benchmarks (run from a clone: `python -m benchmarks --help`; not part of the installed package).

By what they measure: sim.py (the reference ODE, the MuJoCo host, bare MuJoCo, the dm_control and batched
environments, the 27-start evaluation), train.py (SAC updates of TorchRL beside sac_reference.py's
plain-PyTorch SAC, and collection), solve.py (whole training runs over seeds), inference.py (an ONNX policy
beside torch); timing.py is what they share.
"""
