"""A cache prefetch hint for compiled kernels.

The path-following kernel reads a few path points per robot from a table of
N x 512 points that is larger than the L2 cache; each robot's body is long enough
that the processor cannot reach the next robot's loads by itself. Asking for a
later robot's points while computing the current one hides that latency.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_READ, _HIGH_LOCALITY, _DATA_CACHE = 0, 3, 1


@intrinsic
def prefetch_point(typingctx: Any, table: Any, row: Any, point: Any) -> Any:
    """Hint that ``table[row, point, 0]`` of a 3-d array will be read soon. No effect on results."""
    if not (isinstance(table, types.Array) and table.ndim == 3):
        return None
    signature = types.void(table, row, point)

    def codegen(context, builder, sig, args):  # pragma: no cover - runs inside the compiler
        array_type = sig.args[0]
        array = context.make_array(array_type)(context, builder, args[0])
        index_type = ir.IntType(64)
        indices = [
            context.cast(builder, value, kind, types.intp) for value, kind in zip(args[1:], sig.args[1:], strict=True)
        ]
        pointer = cgutils.get_item_pointer2(
            context,
            builder,
            data=array.data,
            shape=cgutils.unpack_tuple(builder, array.shape),
            strides=cgutils.unpack_tuple(builder, array.strides),
            layout=array_type.layout,
            inds=[*indices, ir.Constant(index_type, 0)],
            wraparound=False,
            boundscheck=False,
        )
        i32 = ir.IntType(32)
        function_type = ir.FunctionType(ir.VoidType(), [pointer.type, i32, i32, i32])
        function = cgutils.get_or_insert_function(builder.module, function_type, "llvm.prefetch.p0")
        flags = [ir.Constant(i32, flag) for flag in (_READ, _HIGH_LOCALITY, _DATA_CACHE)]
        builder.call(function, [pointer, *flags])
        return context.get_dummy_value()

    return signature, codegen
