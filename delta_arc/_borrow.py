"""Borrowed arrays: views that numba does not reference-count, for a kernel's hot loop.

numba counts references to every array it holds: binding an array taken out of a tuple,
passing it on to a callee that is not inlined, slicing it, each costs an atomic increment and a
decrement of the array's memory info (``NRT_incref`` / ``NRT_decref``). The compiled block of
ticks hands its arguments to a dozen kernels each tick (the plant's, the stages', the
controller's and the model's); under ``perf`` the counting took about 2 % of the paper run's
whole loop. A borrowed array has the same data, shape and strides and no memory info, so every
count on it (and on any view of it) does nothing. It is valid as long as the array it borrows
from lives: `borrowed` is for a kernel's arguments (the caller holds them for the call) and for
arrays the kernel keeps alive itself (`keep_alive`).
"""

from __future__ import annotations

from typing import Any, cast

from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["borrowed", "borrowed_view", "keep_alive"]


def _borrowable(t: Any) -> bool:  # a numba type
    return isinstance(t, types.Array) or (
        isinstance(t, types.BaseTuple) and all(_borrowable(item) for item in cast(Any, t))
    )


def _borrow(context, builder, t, value):
    if isinstance(t, types.BaseTuple):
        items = cgutils.unpack_tuple(builder, value, len(t))
        views = [_borrow(context, builder, ti, item) for ti, item in zip(t, items, strict=True)]
        return context.make_tuple(builder, t, views)
    array = make_array(t)(context, builder, value=value)
    view = make_array(t)(context, builder)
    populate_array(
        view, data=array.data, shape=array.shape, strides=array.strides,
        itemsize=array.itemsize, meminfo=None,
    )  # fmt: skip
    return view._getvalue()


@intrinsic
def borrowed(typingctx, value):  # pragma: no cover - compiled
    """``value`` (an array, or a tuple of arrays and such tuples) borrowed (module doc)."""
    if not _borrowable(value):
        return None

    def codegen(context, builder, signature, args):
        return _borrow(context, builder, signature.args[0], args[0])

    return value(value), codegen


@intrinsic
def borrowed_view(typingctx, base, at, shape):  # pragma: no cover - compiled
    """``base[at:at + prod(shape)]`` as a C-contiguous array of ``shape``, not reference-counted.

    numba reshapes a slice through a C helper, and counts references to the view; in the
    five-bar's twin, a 4-joint model evaluated a few times a call, the two took a fifth of its
    time (``perf``). The Pinocchio twin carves its scratch and reads its model's arrays through
    such views; each lives only within the call whose arrays it views.

    Unchecked, for its compile cost (a check that raises, at each of its thirty call sites,
    made the twin's compile 13 s -> 19 s): the twin's model arrays are laid out by
    `pinocchio_twin._pack` from the same fields its kernels read, and each of its kernels checks
    its scratch once (`pinocchio_twin._carved`).
    """
    nd = len(shape) if isinstance(shape, types.BaseTuple) else 0
    if not (isinstance(base, types.Array) and base.ndim == 1 and base.layout == "C" and nd):
        return None
    result = base.copy(ndim=nd, layout="C")

    def codegen(context, builder, signature, args):
        base_type, at_type, shape_type = signature.args
        array = make_array(base_type)(context, builder, value=args[0])
        offset = context.cast(builder, args[1], at_type, types.intp)
        dims = [
            context.cast(builder, d, t, types.intp)
            for d, t in zip(cgutils.unpack_tuple(builder, args[2], nd), shape_type, strict=True)
        ]
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(array.data.type.pointee))
        strides, stride = [], itemsize
        for d in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, d)
        view = make_array(signature.return_type)(context, builder)
        populate_array(
            view, data=builder.gep(array.data, [offset]), shape=dims, strides=strides,
            itemsize=itemsize, meminfo=None,
        )  # fmt: skip
        return view._getvalue()

    return result(base, at, shape), codegen


@intrinsic
def keep_alive(typingctx, array):  # pragma: no cover - compiled
    """A use of ``array`` that emits nothing: numba frees an array after its last use.

    A kernel that borrows an array it allocated calls this on the array where the borrowed
    views are last used.
    """

    def codegen(context, builder, signature, args):
        return context.get_dummy_value()

    return types.none(array), codegen
