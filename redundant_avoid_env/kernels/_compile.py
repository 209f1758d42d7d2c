"""How the kernels are compiled: the ``njit`` options of entry points (``_jit``) and of inlined row functions
(``_row``), and ``borrowed`` / ``keep_alive``, the reference-count-free views of the row loops."""

from __future__ import annotations

import numba.core.config
from numba.core import cgutils
from numba.core import types as nb_types
from numba.core.extending import intrinsic

from .._jit import njit  # numba's njit, with a cache that survives a read-only file system

_jit = njit(cache=True, error_model="numpy")
# Row functions are inlined into the loops that call them (numba IR inlining). Every array a row function
# receives, and every view taken per row, costs an atomic reference-count increment and decrement per call
# unless numba prunes them, which it does for simple functions with one exit only (perf: ~80% of the step's
# time went there). Hence the row loops live in controller_rows / observe_rows with their buffers bound once
# per call, and no inlined row function returns early.
_row = njit(cache=True, error_model="numpy", inline="always")
_EPS = 2.220446049250313e-16


# Reference counting, switched off where it is provably not needed. Every array an inlined row function receives
# is bound to a new variable and counted (an atomic increment and decrement on its memory's counter); numba prunes
# the pairs only in simple control flow, and with a row loop around calls with many buffer arguments ~20 % of the
# step went to those atomics (perf: NRT_incref / NRT_decref). ``borrowed`` gives the loops views that carry no
# counter (a null meminfo, which NRT_incref and NRT_decref skip and LLVM folds away); they are used only within
# the call, while the owners are alive: the caller's arrays, and the work buffers held by ``keep_alive`` until
# after the loop. (Never returned to Python: a borrowed view owns nothing.)
if numba.core.config.DISABLE_JIT:
    def borrowed(arrays):
        return arrays

    def keep_alive(arrays):
        return None
else:
    def _without_counter(context, builder, array_type, value):
        array = context.make_array(array_type)(context, builder, value=value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        array.parent = cgutils.get_null_value(array.parent.type)
        return array._getvalue()

    @intrinsic
    def borrowed(typingctx, arrays):  # pragma: no cover - compiled
        """An array, or a tuple of arrays, as views without a reference count (see above)."""
        if isinstance(arrays, nb_types.Array):
            def codegen(context, builder, signature, args):
                return _without_counter(context, builder, signature.args[0], args[0])
        elif isinstance(arrays, nb_types.BaseTuple) and all(isinstance(a, nb_types.Array) for a in arrays):
            def codegen(context, builder, signature, args):
                views = [_without_counter(context, builder, a, builder.extract_value(args[0], k))
                         for k, a in enumerate(signature.args[0])]
                return context.make_tuple(builder, signature.return_type, views)
        else:
            return None
        return arrays(arrays), codegen

    @intrinsic
    def keep_alive(typingctx, arrays):  # pragma: no cover - compiled
        """A use of ``arrays`` (no code): numba keeps a variable, and what it owns, until its last use."""
        def codegen(context, builder, signature, args):
            return context.get_dummy_value()

        return nb_types.none(arrays), codegen
