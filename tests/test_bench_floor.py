"""The floors of benchmarks/floor.py: the counts they rest on."""

from __future__ import annotations

from benchmarks.floor import (
    FUSED_BYTES_PER_HELICOPTER,
    aero_operations,
    batched_step_floor_s,
    sac_update_flops,
)


def test_update_flops_count_every_matrix_product():
    # One hidden layer of 3: actor 2 -> 3 -> 2 (mean and log-std of 1 action), critic 3 -> 3 -> 1, batch 10.
    actor = 2 * 10 * (2 * 3 + 3 * 2)
    critic = 2 * 10 * (3 * 3 + 3 * 1)
    assert sac_update_flops(2, 1, (3,), (3,), 10) == 4 * actor + 12 * critic


def test_aero_operations_are_per_step_not_per_helicopter():
    count = aero_operations(4)
    assert 50 < count < 400
    assert aero_operations(9) == count  # the same calls on longer arrays


def test_the_floor_adds_a_fused_aero_pass_to_mujoco():
    peaks = {"fp64_gemm_flop_per_s": 1e9, "cache_bandwidth_bytes_per_s": 1e12}
    floor = batched_step_floor_s(100, 1e-4, peaks, 200)
    assert floor["aero_floor_s"] == 200 * 100 / 1e9  # compute-bound here
    assert floor["floor_s"] == floor["aero_floor_s"] + 1e-4
    slow_memory = batched_step_floor_s(100, 1e-4, {**peaks, "cache_bandwidth_bytes_per_s": 1e6}, 200)
    assert slow_memory["aero_floor_s"] == FUSED_BYTES_PER_HELICOPTER * 100 / 1e6
