"""Compile, on a machine without a GPU, the CUDA binaries of every Warp module a command loads.

The device machines start with an empty Warp kernel cache, so a GPU run first spends
minutes compiling (NVRTC) the ~100 modules of a two-phase step.  NVRTC ships inside
Warp and needs no driver, so this script runs a command on the CPU (at a small size: the
module hashes do not depend on the grid) and, each time a module is loaded for the CPU,
also compiles it for the GPU: CUBIN for ``--arch`` (90 = H100/H200) and PTX for the
default PTX target (75), whichever the device's driver will ask for.  The binaries land
in ``$WARP_CACHE_PATH/<warp version>/``; carry that folder to the device and set
``WARP_CACHE_PATH`` there to it.

    WARP_CACHE_PATH=.wcache python benchmarks/aot_cuda.py -- -m warpvofdp cases/single_bubble.py \\
        --device cpu --set resolution=4 --end-time 1e-3 --no-rrd --quiet
    WARP_CACHE_PATH=.wcache python benchmarks/aot_cuda.py -- benchmarks/poisson.py --device cpu --sizes 8

Everything after ``--`` is what ``python`` would get: ``-m module args`` or ``script args``.
"""
from __future__ import annotations

import argparse
import logging
import runpy
import sys


def install(arch: int, ptx_arch: int = 75) -> set:
    import warp as wp
    # Warp's internal Module class: no public hook runs on every module's load, and this needs one
    from warp._src import context

    done: set = set()
    original = context.Module.load

    def load(self, device, *args, **kwargs):
        result = original(self, device, *args, **kwargs)
        key = self.name
        if key not in done and context.runtime.get_device(device).is_cpu:
            done.add(key)
            try:
                wp.compile_aot_module(self, arch=arch, use_ptx=False)
                wp.compile_aot_module(self, arch=ptx_arch, use_ptx=True)
            except Exception as exc:  # noqa: BLE001 - a module that fails here compiles on the device
                logging.getLogger("aot_cuda").warning("%s: %s", key, exc)
        return result

    context.Module.load = load
    return done


def main() -> int:
    argv = sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                     usage="%(prog)s [-h] [--arch ARCH] -- (-m module | script) [args ...]")
    parser.add_argument("--arch", type=int, default=90, help="CUDA arch of the CUBIN (90: H100/H200)")
    split = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    command = argv[split + 1:]
    if not command or (command[0] == "-m" and len(command) < 2):
        parser.error("give the command after --: -m module args, or script args")
    done = install(args.arch)
    try:
        if command[0] == "-m":
            sys.argv = [command[1], *command[2:]]
            runpy.run_module(command[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = command
            runpy.run_path(command[0], run_name="__main__")
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    print(f"aot_cuda: {len(done)} modules compiled for sm_{args.arch} (cubin) and PTX", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
