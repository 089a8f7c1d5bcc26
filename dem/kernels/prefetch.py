"""A software prefetch for the contact loops (njit).

Written by hand because Numba exposes no prefetch: this intrinsic emits LLVM's
``llvm.prefetch`` (an x86 ``prefetcht0``).  The contact loop's body is several hundred
instructions a contact, more than the core's reorder window holds, so the loads of the next
contacts' partner rows (found through two indirections, ``nbr[cidx[q]]``) cannot start before
the current contact's arithmetic ends: each contact would wait for its partner's rows from L2
or beyond.  Fetching them a few contacts ahead hides that wait.  A prefetch changes no value:
results stay the same to the bit.
"""
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, arr, row):
    """Hint the cache to load the first line of ``arr[row]`` (any array, an integer row;
    the row is not bounds-checked: a prefetch of an address outside the array does not fault,
    it only fetches a useless line; read access, kept in every cache level)."""
    if not isinstance(arr, types.Array) or not isinstance(row, types.Integer):
        return None
    sig = types.void(arr, row)

    def codegen(context, builder, signature, args):
        aty = signature.args[0]
        ary = context.make_array(aty)(context, builder, args[0])
        strides = cgutils.unpack_tuple(builder, ary.strides, aty.ndim)
        byte_ptr = ir.IntType(8).as_pointer()
        row_index = args[1]
        if row_index.type.width < strides[0].type.width:
            extend = builder.sext if signature.args[1].signed else builder.zext
            row_index = extend(row_index, strides[0].type)
        ptr = builder.gep(builder.bitcast(ary.data, byte_ptr), [builder.mul(row_index, strides[0])])
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [byte_ptr, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        # (address, 0 = read, 3 = keep in every cache level, 1 = data cache)
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
