"""The global symbols an ELF object defines and leaves undefined (numba's cached object code).

Read from the object's symbol table (``SHT_SYMTAB``) with ``struct``: 64-bit little-endian ELF
only, what numba's JIT emits on Linux. Used by ``quadform.lazybitcode`` (the names a cached
library defines, without parsing its bitcode) and ``quadform.runimage`` (the names a run image
needs resolved before MCJIT may finalise it).
"""
from __future__ import annotations

import struct


def symbols(obj: bytes) -> tuple[set[str], set[str]]:
    """(defined, undefined) global symbols of an ELF64 little-endian object (weak undefined ones
    left out: they may stay unresolved). ValueError if ``obj`` is not one."""
    try:
        if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
            raise ValueError("not an ELF64 little-endian object")
        (shoff,) = struct.unpack_from("<Q", obj, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
        if shentsize != 64:
            raise ValueError("unexpected section header size")
        sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + i * 64) for i in range(shnum)]
        defined: set[str] = set()
        undefined: set[str] = set()
        for _, kind, _, _, offset, size, link, _, _, entsize in sections:
            if kind != 2:  # SHT_SYMTAB
                continue
            if entsize != 24:
                raise ValueError("unexpected symbol size")
            strtab = sections[link][4]
            for k in range(size // 24):
                st_name, st_info, _, st_shndx, _, _ = struct.unpack_from("<IBBHQQ", obj, offset + 24 * k)
                bind = st_info >> 4
                if not st_name or bind not in (1, 2):  # STB_GLOBAL, STB_WEAK
                    continue
                start = strtab + st_name
                name = obj[start:obj.index(b"\0", start)].decode()
                if st_shndx != 0:
                    defined.add(name)
                elif bind == 1:
                    undefined.add(name)
        return defined, undefined
    except (struct.error, IndexError, UnicodeDecodeError) as e:
        raise ValueError(f"malformed ELF object: {e}") from e
