"""Controllers, evaluation, TorchRL SAC training, benchmarks and the `heli` command line."""
