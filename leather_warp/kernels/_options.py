"""Module options and helpers shared by the kernel modules."""

import warp as wp

DETERMINISTIC_CPU = {
    # Warp's default CPU flags include -march=native, which lets the compiler use FMA and wider
    # vectors where the host has them: results then depend on the CPU model, and the growth
    # (an instability) amplifies last-bit differences into another pattern. A generic x86-64 /
    # AArch64 target keeps "same parameters and seed, same bytes" across machines, for about
    # 10-20 % of speed (measured on the synthesis kernels). Warp's raised inlining thresholds stay.
    "cpu_compiler_flags": "-mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000",
    # Nothing in the package differentiates its kernels, and compiling their adjoints as well made
    # a fresh kernel cache take 21.1 s instead of 8.8 s on the 2-core CPU (all five modules, the
    # first run on a new machine; measured once each way; the shipped setting is the bench row
    # "kernel modules compiled into an empty kernel cache"). A caller who wants
    # gradients through a kernel turns it back on before the module's first launch:
    # ``wp.set_module_options({"enable_backward": True}, module=leather_warp.kernels.mass_spring)``.
    "enable_backward": False,
}


def make_struct(struct, **fields):
    """An instance of the ``wp.struct`` ``struct`` with every field set by name.

    Warp leaves a field that is not set at zero (or an empty array); here a missing or unknown
    name raises ``TypeError`` instead, so a kernel never runs with a constant left out.
    """
    missing = [n for n in struct.vars if n not in fields]
    unknown = [n for n in fields if n not in struct.vars]
    if missing or unknown:
        raise TypeError(f"{struct.key}: missing {missing or 'none'}, unknown {unknown or 'none'}")
    s = struct()
    for name in struct.vars:  # in declaration order
        setattr(s, name, fields[name])
    return s


def check_shapes(where: str, rule: str, **arrays) -> None:
    """``ValueError`` naming ``where``, the arrays and the ``rule`` unless they agree: an array by
    its length (first axis; a NumPy ``(V, 2)`` array that Warp takes as ``V`` ``vec2`` has ``V``),
    a tuple as the whole shape it stands for.

    The launch wrappers check the lengths of the arrays they pass: a kernel indexes its arrays by
    the launch's thread index and by the indices it reads, and Warp checks neither outside debug
    mode (``wp.config.mode = "debug"``), so a short array would be read or written past its end.
    What the arrays hold (indices in range, counter-clockwise triangles) is not checked.
    """
    shapes = {name: tuple(a) if isinstance(a, tuple) else (a.shape[0],) for name, a in arrays.items()}
    if len(set(shapes.values())) > 1:
        given = ", ".join(f"{name} {shape}" for name, shape in shapes.items())
        raise ValueError(f"{where}: shapes {given}: allowed {rule}")


def launch(kernel, dim, args, device=None, record_cmd=False):
    """``wp.launch(kernel, dim, inputs=args)`` on ``device`` (default: Warp's current one); with
    ``record_cmd`` the recorded :class:`warp.Launch`, to replay with ``.launch()``."""
    return wp.launch(kernel, dim, inputs=list(args), device=device, record_cmd=record_cmd)
