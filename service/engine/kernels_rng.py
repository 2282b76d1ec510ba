"""numpy's counter-keyed streams, bit for bit, inside compiled kernels.

The samplers (:mod:`service.engine.samplers`) draw from one ``np.random.Generator(PCG64(SeedSequence([seed,
stream, block])))`` per block of :data:`service.engine.samplers.BLOCK` photosites.  The compiled kernels
(:mod:`service.engine.kernels`) must draw the very same numbers, so this module re-implements, in numba:

* ``SeedSequence``'s entropy pool and ``generate_state`` (numpy's ``bit_generator.pyx``: the hash-mix of
  O'Neill's seed_seq proposal, 4 × 32-bit pool words, the ``INIT_A/MULT_A/INIT_B/MULT_B`` constants);
* PCG64 (O'Neill 2014, the 128-bit LCG with XSL-RR output, numpy's default multiplier), seeded as
  ``pcg64_set_seed`` does (state from the first two 64-bit words, increment from the last two);
* ``Generator.random`` (53 high bits × 2⁻⁵³) and the full-range ``integers(0, 2**32, dtype=uint32)``
  (``next_uint32``: the low half of a 64-bit draw, then its high half).

128-bit products are formed from 64-bit halves (wrapping uint64 arithmetic).  Tests compare every function
with numpy on many seeds (tests/test_kernels.py).

References
----------
O'Neill, M. E. (2014). PCG: A family of simple fast space-efficient statistically good algorithms for
random number generation. Harvey Mudd College, HMC-CS-2014-0905. https://www.pcg-random.org/paper.html

Harris, C. R. et al. (2020). Array programming with NumPy. *Nature*, 585, 357–362.
https://doi.org/10.1038/s41586-020-2649-2 (``numpy.random``: SeedSequence, PCG64, Generator)
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

__all__ = ["block_states", "draw_double", "draw_uint64", "seed_words"]

_U64 = np.uint64
_M32 = _U64(0xFFFFFFFF)
_INIT_A = _U64(0x43B0D7E5)
_MULT_A = _U64(0x931E8875)
_INIT_B = _U64(0x8B51F9DD)
_MULT_B = _U64(0x58F38DED)
_MIX_L = _U64(0xCA01F9DD)
_MIX_R = _U64(0x4973F715)
_S16 = _U64(16)
_S32 = _U64(32)
# numpy's PCG_DEFAULT_MULTIPLIER_128 = 0x2360ED051FC65DA44385DF649FCCF645
_MUL_HI = _U64(0x2360ED051FC65DA4)
_MUL_LO = _U64(0x4385DF649FCCF645)


def seed_words(values: tuple[int, ...] | list[int]) -> np.ndarray:
    """The uint32 entropy words numpy's SeedSequence makes of a list of non-negative ints (each int split
    into 32-bit words, least significant first; 0 gives one word 0)."""
    words: list[int] = []
    for v in values:
        v = int(v)
        if v < 0:
            raise ValueError("seed values must be non-negative")
        if v == 0:
            words.append(0)
        while v:
            words.append(v & 0xFFFFFFFF)
            v >>= 32
    return np.asarray(words, dtype=np.uint64)


@numba.njit(cache=True, inline="always")
def _hashmix(value: np.uint64, hc: np.ndarray) -> np.uint64:  # pragma: no cover - compiled
    value = (value ^ hc[0]) & _M32
    hc[0] = (hc[0] * _MULT_A) & _M32
    value = (value * hc[0]) & _M32
    value ^= value >> _S16
    return value


@numba.njit(cache=True, inline="always")
def _mix(x: np.uint64, y: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    r = ((_MIX_L * x) - (_MIX_R * y)) & _M32
    r ^= r >> _S16
    return r


@numba.njit(cache=True)
def _seed_state(entropy: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """SeedSequence(entropy words).generate_state(4, uint64) into out[0:4]."""
    pool = np.zeros(4, dtype=np.uint64)
    hc = np.empty(1, dtype=np.uint64)
    hc[0] = _INIT_A
    n = entropy.shape[0]
    for i in range(4):
        pool[i] = _hashmix(entropy[i] if i < n else _U64(0), hc)
    for i_src in range(4):
        for i_dst in range(4):
            if i_src != i_dst:
                pool[i_dst] = _mix(pool[i_dst], _hashmix(pool[i_src], hc))
    for i_src in range(4, n):
        for i_dst in range(4):
            pool[i_dst] = _mix(pool[i_dst], _hashmix(entropy[i_src], hc))
    h = _INIT_B
    for w in range(4):
        lo = _U64(0)
        for half in range(2):
            v = (pool[(2 * w + half) % 4] ^ h) & _M32
            h = (h * _MULT_B) & _M32
            v = (v * h) & _M32
            v ^= v >> _S16
            if half == 0:
                lo = v
            else:
                out[w] = lo | (v << _S32)


def _mulhi64_typer(typingctx: Any, a: Any, b: Any) -> tuple[Any, Any]:  # pragma: no cover - compiled
    """High 64 bits of the 128-bit product a·b (one LLVM i128 multiply)."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        return builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), ir.IntType(64))

    return sig, codegen


_mulhi64: Any = intrinsic(_mulhi64_typer)


@numba.njit(cache=True, inline="always")
def _step2(s_hi: np.uint64, s_lo: np.uint64, i_hi: np.uint64, i_lo: np.uint64) -> tuple[np.uint64, np.uint64]:
    """(state · MUL + inc) mod 2¹²⁸ on 64-bit halves."""  # pragma: no cover - compiled
    lo = s_lo * _MUL_LO
    hi = _mulhi64(s_lo, _MUL_LO) + s_lo * _MUL_HI + s_hi * _MUL_LO
    new_lo = lo + i_lo
    carry = _U64(1) if new_lo < lo else _U64(0)
    return hi + i_hi + carry, new_lo


@numba.njit(cache=True, inline="always")
def draw_uint64(
    s_hi: np.uint64, s_lo: np.uint64, i_hi: np.uint64, i_lo: np.uint64
) -> tuple[np.uint64, np.uint64, np.uint64]:  # pragma: no cover - compiled
    """(next PCG64 output, new state hi, new state lo), the state held in registers."""
    s_hi, s_lo = _step2(s_hi, s_lo, i_hi, i_lo)
    x = s_hi ^ s_lo
    rot = s_hi >> _U64(58)
    return (x >> rot) | (x << ((_U64(64) - rot) & _U64(63))), s_hi, s_lo


@numba.njit(cache=True, inline="always")
def draw_double(
    s_hi: np.uint64, s_lo: np.uint64, i_hi: np.uint64, i_lo: np.uint64
) -> tuple[float, np.uint64, np.uint64]:  # pragma: no cover - compiled
    """(``Generator.random()``, new state hi, new state lo)."""
    v, s_hi, s_lo = draw_uint64(s_hi, s_lo, i_hi, i_lo)
    return float(v >> _U64(11)) * (1.0 / 9007199254740992.0), s_hi, s_lo


@numba.njit(cache=True, inline="always")
def _step(st: np.ndarray) -> None:  # pragma: no cover - compiled
    """state ← state · MUL + inc (mod 2¹²⁸); st = [state_hi, state_lo, inc_hi, inc_lo]."""
    st[0], st[1] = _step2(st[0], st[1], st[2], st[3])


@numba.njit(cache=True)
def _seed_pcg(st: np.ndarray, words: np.ndarray) -> None:  # pragma: no cover - compiled
    """pcg64_set_seed: state 0, inc = (initseq << 1) | 1, step, state += initstate, step."""
    init_hi, init_lo, seq_hi, seq_lo = words[0], words[1], words[2], words[3]
    st[2] = (seq_hi << _U64(1)) | (seq_lo >> _U64(63))
    st[3] = (seq_lo << _U64(1)) | _U64(1)
    st[0] = _U64(0)
    st[1] = _U64(0)
    _step(st)
    lo = st[1] + init_lo
    carry = _U64(1) if lo < st[1] else _U64(0)
    st[0] = st[0] + init_hi + carry
    st[1] = lo
    _step(st)


@numba.njit(cache=True)
def _block_states(prefix: np.ndarray, first_block: int, nblocks: int) -> np.ndarray:  # pragma: no cover
    # serial: about 0.1 µs per block, far below a parallel region's start-up on a busy machine
    out = np.empty((nblocks, 4), dtype=np.uint64)
    n = prefix.shape[0]
    for b in range(nblocks):
        v = first_block + b
        ent = np.empty(n + 2, dtype=np.uint64)
        ent[:n] = prefix
        m = n
        if v == 0:
            ent[m] = 0
            m += 1
        else:
            while v:
                ent[m] = v & 0xFFFFFFFF
                v >>= 32
                m += 1
        words = np.empty(4, dtype=np.uint64)
        _seed_state(ent[:m], words)
        st = np.empty(4, dtype=np.uint64)
        _seed_pcg(st, words)
        out[b] = st
    return out


def block_states(seed: int, stream: int, first_block: int, nblocks: int) -> np.ndarray:
    """PCG64 states (nblocks, 4: state hi, lo, inc hi, lo) of the generators
    ``PCG64(SeedSequence([seed, stream, b]))`` for b = first_block .. first_block + nblocks − 1."""
    return _block_states(seed_words((seed, stream)), int(first_block), int(nblocks))
