"""Kernels called through their address: a composed loop that does not link its callees in.

numba compiles a call from one kernel to another by linking the callee's code into the caller's
module and generating machine code for all of it again. The compiled loop calls a controller's
``step`` and a nominal model's ``terms``: linked in, every pairing of controller and model was a
composition of its own, compiled on its first use (2-3 s each, a third of it the callees'
machine code generated again, the Delta's Pinocchio twin the largest), and a user's controller
recompiled the whole loop at each edit.

Here a kernel compiled for one signature is a value instead, a `NativeKernel`: its machine
code's address, typed by its signature (`NativeKernelType`). The loop takes it as an argument
and `call` calls it through the address, with numba's own calling convention, as numba calls a
linked callee: the same arguments, the same return value, an exception raised in the callee
propagates to the caller. So one compiled loop serves every controller and model whose kernels
take the same argument types, and the loop's machine code, cached on disk, holds no address:
the addresses come in with the arguments of each call. A callee linked in was not inlined
either (numba runs its inlining pass at -O0 on the final module), so the loop runs as fast: the
same block both ways, alternating in one process, took the same time a tick to within 1 %
(the README's speed section).
"""

from __future__ import annotations

import inspect
from typing import Any

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import NativeValue, intrinsic, models, register_model, unbox

__all__ = ["NativeKernel", "NativeKernelType", "call"]


class NativeKernelType(types.Type):
    """The numba type of a `NativeKernel`: the kernel's return type and argument types."""

    def __init__(self, return_type: types.Type, args: tuple[types.Type, ...]) -> None:
        self.return_type, self.args = return_type, tuple(args)
        listed = ", ".join(map(str, self.args))
        super().__init__(name=f"NativeKernel[{self.return_type}({listed})]")

    @property
    def key(self) -> tuple[types.Type, tuple[types.Type, ...]]:
        return self.return_type, self.args


class NativeKernel:
    """A kernel's machine code for one signature, to pass to compiled code that `call`s it.

    Compiles ``dispatcher`` for ``args`` (or loads it from the disk cache) on construction and
    keeps the compiled code alive as long as this object.

    Args:
        dispatcher: A numba-compiled function (``njit``).
        args: The numba types it is called with, exactly as the caller passes them.

    Raises:
        numba.core.errors.NumbaError: Where the kernel does not compile for these types (a
            ``TypingError`` for a kernel that takes another number of arguments).
    """

    __slots__ = ("address", "args", "return_type", "_compiled", "_numba_type_")

    def __init__(self, dispatcher: Any, args: tuple[types.Type, ...]) -> None:
        args = tuple(args)
        parameters = inspect.signature(dispatcher.py_func)
        try:
            parameters.bind(*args)
        except TypeError as exc:  # numba's own is a plain TypeError, not a NumbaError
            raise TypingError(f"{dispatcher.py_func.__name__}{parameters}: {exc}") from None
        dispatcher.compile(args)
        compiled = dispatcher.overloads[args]
        self.address: int = compiled.library.get_pointer_to_function(compiled.fndesc.llvm_func_name)
        self.args, self.return_type = args, compiled.signature.return_type
        self._numba_type_ = NativeKernelType(self.return_type, self.args)  # numba's typeof
        self._compiled = (dispatcher, compiled)  # reads it: the quickest dispatch

    @property
    def numba_type(self) -> NativeKernelType:
        """Its numba type (what compiled code that takes it is compiled for)."""
        return self._numba_type_


@register_model(NativeKernelType)
class _NativeKernelModel(models.PrimitiveModel):
    def __init__(self, dmm: Any, fe_type: NativeKernelType) -> None:
        super().__init__(dmm, fe_type, ir.IntType(64))  # the address


@unbox(NativeKernelType)
def _unbox_native(_typ: NativeKernelType, obj: Any, c: Any) -> NativeValue:
    address = c.pyapi.object_getattr_string(obj, "address")
    value = c.pyapi.long_as_ulonglong(address)
    c.pyapi.decref(address)
    return NativeValue(value, is_error=c.pyapi.c_api_error())


@intrinsic
def call(typingctx: Any, fn: Any, *args: Any) -> Any:  # pragma: no cover - compiled
    """``call(fn, *args)``: the `NativeKernel` ``fn`` called with ``args`` (compiled code only).

    The arguments must have the types ``fn`` was compiled for: anything else is refused when
    the caller compiles (the machine code would read its arguments wrongly).
    """
    if not isinstance(fn, NativeKernelType):
        return None
    if tuple(args) != fn.args:
        given = ", ".join(map(str, args))
        raise TypingError(f"{fn} called with ({given})")
    signature = fn.return_type(fn, types.StarArgTuple.from_types(tuple(args)))

    def codegen(context: Any, builder: Any, sig: Any, llargs: Any) -> Any:
        call_conv = context.call_conv
        fnty = call_conv.get_function_type(fn.return_type, fn.args)
        callee = builder.inttoptr(llargs[0], fnty.as_pointer())
        values = cgutils.unpack_tuple(builder, llargs[1])
        status, result = call_conv.call_function(builder, callee, fn.return_type, fn.args, values)
        with cgutils.if_unlikely(builder, status.is_error):
            call_conv.return_status_propagate(builder, status)
        return result

    return signature, codegen
