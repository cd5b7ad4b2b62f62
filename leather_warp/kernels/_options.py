"""Module options shared by the kernel modules."""

DETERMINISTIC_CPU = {
    # Warp's default CPU flags include -march=native, which lets the compiler use FMA and wider
    # vectors where the host has them: results then depend on the CPU model, and the growth
    # (an instability) amplifies last-bit differences into another pattern. A generic x86-64 /
    # AArch64 target keeps "same parameters and seed, same bytes" across machines, for about
    # 10-20 % of speed (measured on the synthesis kernels). Warp's raised inlining thresholds stay.
    "cpu_compiler_flags": "-mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000",
}
