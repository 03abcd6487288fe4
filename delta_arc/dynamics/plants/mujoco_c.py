"""MuJoCo's ``mj_step`` callable from compiled code, so a whole block of ticks runs in one call.

The Python bindings' ``mujoco.mj_step(m, d)`` costs a Python call per physics step. Compiled
kernels call the C function of the same shared library instead, on the raw ``mjModel*`` and
``mjData*`` of the Python objects (``MjModel._address``, ``MjData._address``): the bindings'
numpy views (``d.qpos``, ``d.qvel``, ...) see every step, and the results are bit for bit those
of ``mujoco.mj_step`` (tested). The symbol is resolved by the JIT linker from the library
loaded here, so kernels that call it stay cacheable on disk.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from delta_arc.errors import DependencyError


def _library_path() -> str:
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    found += sorted(glob.glob(os.path.join(here, "libmujoco*.dylib")))
    found += sorted(glob.glob(os.path.join(here, "mujoco.dll")))
    if not found:
        raise DependencyError(
            f"no MuJoCo shared library next to {mujoco.__file__}; reinstall mujoco "
            '(pip install --force-reinstall mujoco) or set run.loop = "python"'
        )
    return found[0]


llvm.load_library_permanently(_library_path())


@intrinsic
def mj_step(typingctx, model_address, data_address):  # pragma: no cover - compiled
    """``mj_step(m, d)`` on raw addresses (int64 from ``m._address``, ``d._address``)."""
    sig = types.void(types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "mj_step")
        builder.call(fn, [builder.inttoptr(args[0], ptr), builder.inttoptr(args[1], ptr)])
        return context.get_dummy_value()

    return sig, codegen
