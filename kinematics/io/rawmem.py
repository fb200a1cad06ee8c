"""Values read and written at raw memory addresses by the formatter's kernel: the one unsafe
part of the library, kept here with its contract.

:mod:`kinematics.io.fastfmt` writes tables whose columns come in blocks of mixed dtypes,
shapes and memory layouts: a ``(n,)`` time column, one ``(n, 3)`` array per marker, a
column-major ``(n, 75)`` angle block and its bool fill flags. Its kernel reads every value
where it lies, at an address computed from a table of the blocks' addresses and strides
(:class:`BlockTable`), not through typed array arguments. As a tuple of arrays, the blocks
would make numba compile the kernel anew for every number and mix of blocks (a ``.trc`` has
one block per marker, and marker sets differ); as one typed array, they must first be copied
side by side. A variant written that way (each piece's blocks copied into one row-major float64
buffer, which the kernel took as a typed argument; not kept) was measured against this one
on the same tables in one process, best of 7 to 9 calls, seven times on a loaded 2-core
machine: the ``.trc`` (31 blocks) took 1.03-1.45 times as long (1.24 or more in six runs),
the ``_angles.csv`` 0.92-1.50 and the ``.mot`` 0.81-1.18. The copy alone cost about a third
of the ``.trc``'s time. Hence the addresses.

Lifetime contract
-----------------
An address is valid only while the array it was taken from is alive and its memory is not
reallocated. Hence:

1. Addresses of arrays are taken here only, by :class:`BlockTable`, never with
   ``ndarray.ctypes.data`` elsewhere. A table holds a reference to every array whose address
   it records (its blocks, and a staging buffer once a block points into one), so none of
   them is freed while the table lives.
2. A kernel is given ``table.layout`` only while the caller keeps ``table`` itself
   referenced, across the whole call (a generator keeps it in its frame between pieces).
3. The arrays are not written to while a kernel reads them (numpy cannot resize an array
   that is referenced; not writing is the caller's promise).
4. A kernel reads block ``b`` only at ``layout[b, 0] + i * layout[b, 1] + c * layout[b, 2]``
   with ``0 <= c < layout[b, 3]`` and ``i`` a row of the block (of the staged rows, once it
   points into a buffer), as :func:`load_float` (float64 blocks, kind 0) or
   :func:`load_byte` (bool blocks, kind 1).

:func:`store_word` writes 8 bytes into a uint8 array without a bounds check: its caller
guarantees ``index + 8 <= buf.size`` (the formatter allocates 8 bytes past its longest text).

``tests/kinematics/io/test_rawmem.py`` checks what can be checked: a table keeps its arrays
and buffers alive, and reads through it give every value of every layout.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["KINDS", "BlockTable", "load_byte", "load_float", "store_word"]

#: The dtypes a table describes, and their kind in :attr:`BlockTable.layout`.
KINDS = {np.dtype(np.float64): 0, np.dtype(np.bool_): 1}


class BlockTable:
    """Addresses and strides of 2-D arrays, for a kernel to read them in place.

    Parameters
    ----------
    blocks : sequence of ndarray, each shape (n_rows, n_cols)
        float64 or bool, any strides; kept referenced by the table.
    decimals : sequence of int
        One per block, stored with it for the formatter.

    Attributes
    ----------
    layout : ndarray of int64, shape (n_blocks, 6)
        Per block: address of its first value, row and column strides in bytes, number of
        columns, kind (see :data:`KINDS`) and decimals. Valid while the table lives.
    """

    def __init__(self, blocks: Sequence[np.ndarray], decimals: Sequence[int]) -> None:
        for m in blocks:
            if m.ndim != 2 or m.dtype not in KINDS:
                raise ValueError(f"a block must be 2-D float64 or bool, found {m.dtype} {m.shape}")
        self._blocks = tuple(blocks)  # every address in layout points into these
        self._buffers: dict[int, np.ndarray] = {}  # or into these
        self.layout = np.array(
            [
                (m.ctypes.data, m.strides[0], m.strides[1], m.shape[1], KINDS[m.dtype], d)
                for m, d in zip(self._blocks, decimals, strict=True)
            ],
            np.int64,
        ).reshape(-1, 6)

    def stage(self, block: int, buffer: np.ndarray, first_row: int) -> None:
        """Point ``block`` into ``buffer``, whose row 0 holds the block's row ``first_row``.

        The kernel then reads rows ``first_row:first_row + len(buffer)`` of the block from
        the buffer; the table keeps the buffer referenced until the block is staged again.
        """
        m = self._blocks[block]
        if buffer.ndim != 2 or buffer.dtype != m.dtype or buffer.shape[1] != m.shape[1]:
            raise ValueError(
                f"block {block} ({m.dtype}, {m.shape[1]} columns) cannot be staged in a "
                f"{buffer.dtype} buffer of shape {buffer.shape}"
            )
        self._buffers[block] = buffer
        self.layout[block, :3] = (
            buffer.ctypes.data - first_row * buffer.strides[0],
            buffer.strides[0],
            buffer.strides[1],
        )


def _loader(value_type, ir_type):  # type: ignore[no-untyped-def]
    """An intrinsic that reads one ``value_type`` at an integer address."""

    @intrinsic
    def load(typingctx, address):  # type: ignore[no-untyped-def]
        def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
            return builder.load(builder.inttoptr(args[0], ir_type.as_pointer()), align=1)

        return value_type(types.int64), codegen

    return load


#: ``load_float(address)``: the float64 at ``address`` (in compiled code only).
load_float = _loader(types.float64, ir.DoubleType())
#: ``load_byte(address)``: the uint8 at ``address`` (in compiled code only).
load_byte = _loader(types.uint8, ir.IntType(8))


@intrinsic
def store_word(typingctx, buf, index, word):  # type: ignore[no-untyped-def]
    """``buf[index:index + 8] = word`` (uint64, native byte order): one unaligned store."""

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        ptr = builder.bitcast(builder.gep(data, [args[1]]), ir.IntType(64).as_pointer())
        builder.store(args[2], ptr, align=1)
        return context.get_dummy_value()

    return types.void(buf, types.uint64, types.uint64), codegen
