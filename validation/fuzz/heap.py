"""The C heap for every array the FMU sees: under the sanitizer, malloc from
the global scope is ASan's, so an FMU reading or writing past a buffer's end is
reported (ctypes arrays live in Python's small-object allocator, which would
hide it)."""
from __future__ import annotations

import ctypes
from ctypes import POINTER, c_char, c_size_t, c_void_p

_LIBC = ctypes.CDLL(None)
calloc = _LIBC.calloc
calloc.argtypes = [c_size_t, c_size_t]
calloc.restype = c_void_p
free = _LIBC.free
free.argtypes = [c_void_p]
free.restype = None


class Heap:
    """The arrays of one call; freed on exit."""

    def __init__(self):
        self._blocks = []

    def array(self, ctype, n: int, values=()):
        addr = calloc(n, ctypes.sizeof(ctype))     # n = 0 still gives a unique pointer
        if not addr:
            raise MemoryError(f"calloc({n}, {ctypes.sizeof(ctype)})")
        self._blocks.append(addr)
        ptr = ctypes.cast(addr, POINTER(ctype))
        for i, v in enumerate(values):
            ptr[i] = v
        return ptr

    def bytes(self, data: bytes, ctype=c_char):
        ptr = self.array(ctype, len(data))
        ctypes.memmove(ptr, data, len(data))
        return ptr

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for addr in self._blocks:
            free(addr)
        self._blocks.clear()
