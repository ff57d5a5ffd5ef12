"""Four float64 lanes as one LLVM vector, for the laned kernel (`hetswarm.sim.lanes`, and the reservoir controller's `act_lanes`).

numba does not vectorise a loop over four lanes by itself (the lanes' accumulators live in arrays
it cannot prove distinct from the positions, so no load may move past a store: benchmarks/NOTES.md,
"Lanes"). These intrinsics give numba a value type `vec` that *is* an LLVM `<4 x double>` (and
`mask`, a `<4 x i64>` of all-ones or all-zeros lanes), with the operations the kernel needs: LLVM keeps such values in one AVX2
register and emits packed instructions (vaddpd, vmulpd, vcmppd, vblendvpd, vsqrtpd).

Every operation is the IEEE-754 operation of the scalar code, lane by lane: add, subtract,
multiply, divide and sqrt are correctly rounded whatever the register width, compares and
selects are exact, and nothing here lets LLVM contract a multiply and an add into a fused
multiply-add (no fast-math flag is set), so a lane computes the scalar kernel's bits. There is no
transcendental here on purpose: sin, cos and tanh stay libm calls, one per lane (a vector library
such as SVML would round differently).
"""

from __future__ import annotations

import operator

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, models, overload, register_model

WIDTH = 4  # lanes per vector: one AVX2 register of float64


class Vec(types.Type):
    def __init__(self):
        super().__init__(name=f"Vec{WIDTH}f64")


class Mask(types.Type):
    def __init__(self):
        super().__init__(name=f"Mask{WIDTH}")


vec = Vec()
mask = Mask()
_VT = ir.VectorType(ir.DoubleType(), WIDTH)
# a mask lane is all ones or all zeros in 64 bits, as AVX's compares make it: kept so, LLVM blends
# with it directly (as <4 x i1> it packed and unpacked every mask, measured 2× slower)
_MT = ir.VectorType(ir.IntType(64), WIDTH)


@register_model(Vec)
class _VecModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _VT)


@register_model(Mask)
class _MaskModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, _MT)


def _row(context, builder, aty, arr, i):
    """A pointer to arr[i, 0:WIDTH] of a C-contiguous 2-d float64 array (the caller's shapes hold)."""
    a = context.make_array(aty)(context, builder, arr)
    shape = cgutils.unpack_tuple(builder, a.shape)
    strides = cgutils.unpack_tuple(builder, a.strides)
    zero = ir.Constant(ir.IntType(64), 0)
    ptr = cgutils.get_item_pointer2(context, builder, a.data, shape, strides, aty.layout, [i, zero], wraparound=False)
    return builder.bitcast(ptr, _VT.as_pointer())


@intrinsic
def load(typingctx, arr, i):
    """arr[i, 0:4] of a C-contiguous (rows, 4) float64 array, as a `vec`."""

    def codegen(context, builder, sig, args):
        return builder.load(_row(context, builder, sig.args[0], args[0], args[1]), align=8)

    return vec(arr, i), codegen


@intrinsic
def store(typingctx, arr, i, v):
    """arr[i, 0:4] = v."""

    def codegen(context, builder, sig, args):
        builder.store(args[2], _row(context, builder, sig.args[0], args[0], args[1]), align=8)
        return context.get_dummy_value()

    return types.none(arr, i, v), codegen


@intrinsic
def splat(typingctx, f):
    """The float f in every lane."""

    def codegen(context, builder, sig, args):
        x = context.cast(builder, args[0], sig.args[0], types.float64)
        v = ir.Constant(_VT, ir.Undefined)
        for k in range(WIDTH):
            v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), k))
        return v

    return vec(f), codegen


def _binary(name):
    @intrinsic
    def op(typingctx, a, b):
        def codegen(context, builder, sig, args):
            return getattr(builder, name)(args[0], args[1])

        return vec(vec, vec), codegen

    return op


add = _binary("fadd")
sub = _binary("fsub")
mul = _binary("fmul")
div = _binary("fdiv")


def _compare(op):
    @intrinsic
    def compare(typingctx, a, b):
        def codegen(context, builder, sig, args):
            # as Python's: False where a NaN is, but for != (True there)
            fcmp = builder.fcmp_unordered if op == "!=" else builder.fcmp_ordered
            return builder.sext(fcmp(op, args[0], args[1]), _MT)

        return mask(vec, vec), codegen

    return compare


lt = _compare("<")
le = _compare("<=")
gt = _compare(">")
ge = _compare(">=")
eq = _compare("==")
ne = _compare("!=")


def _logical(name):
    @intrinsic
    def op(typingctx, a, b):
        def codegen(context, builder, sig, args):
            return getattr(builder, name)(args[0], args[1])

        return mask(mask, mask), codegen

    return op


both = _logical("and_")
either = _logical("or_")


@intrinsic
def negate(typingctx, m):
    """not m, lane by lane."""

    def codegen(context, builder, sig, args):
        return builder.not_(args[0])

    return mask(mask), codegen


@intrinsic
def select(typingctx, m, a, b):
    """a where m, else b: the scalar code's branch, bit for bit, as a blend."""

    def codegen(context, builder, sig, args):
        lanes = builder.icmp_signed("<", args[0], ir.Constant(_MT, None))  # the sign bit: as vblendvpd reads it
        return builder.select(lanes, args[1], args[2])

    return vec(mask, vec, vec), codegen


@intrinsic
def neg(typingctx, a):
    """-a, lane by lane: the sign flipped (not 0 - a, which differs for a zero)."""

    def codegen(context, builder, sig, args):
        return builder.fneg(args[0])

    return vec(vec), codegen


def _unary(llvm_name):
    @intrinsic
    def op(typingctx, a):
        def codegen(context, builder, sig, args):
            fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(_VT, [_VT]), llvm_name)
            return builder.call(fn, [args[0]])

        return vec(vec), codegen

    return op


sqrt = _unary(f"llvm.sqrt.v{WIDTH}f64")  # IEEE: correctly rounded, as math.sqrt
absolute = _unary(f"llvm.fabs.v{WIDTH}f64")
floor = _unary(f"llvm.floor.v{WIDTH}f64")  # exact, as math.floor
ceil = _unary(f"llvm.ceil.v{WIDTH}f64")  # exact, as np.ceil


@njit(cache=True, inline="always")
def larger(a, b):
    """Python's max(a, b) lane by lane (b if b > a else a, as numba compiles it)."""
    return select(gt(b, a), b, a)


@njit(cache=True, inline="always")
def smaller(a, b):
    """Python's min(a, b) lane by lane (b if b < a else a)."""
    return select(lt(b, a), b, a)


@intrinsic
def any_of(typingctx, m):
    """Whether m holds in some lane."""

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], ir.IntType(64 * WIDTH))
        return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(64 * WIDTH), 0))

    return types.boolean(mask), codegen


@intrinsic
def lane_of(typingctx, v, k):
    """Lane k of v, a float."""

    def codegen(context, builder, sig, args):
        return builder.extract_element(args[0], args[1])

    return types.float64(vec, k), codegen


@intrinsic
def pow2(typingctx, k):
    """2^k lane by lane, for integral k in [−1022, 1023], made exactly from its bits."""

    def codegen(context, builder, sig, args):
        it = ir.VectorType(ir.IntType(64), WIDTH)
        biased = builder.add(builder.fptosi(args[0], it), ir.Constant(it, [1023] * WIDTH))
        return builder.bitcast(builder.shl(biased, ir.Constant(it, [52] * WIDTH)), _VT)

    return vec(vec), codegen


@intrinsic
def exponent_field(typingctx, v):
    """Each lane's biased exponent field (0 … 2047, bits 52-62) as a float, read from its bits."""

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], _MT)
        field = builder.and_(builder.lshr(bits, ir.Constant(_MT, [52] * WIDTH)), ir.Constant(_MT, [0x7FF] * WIDTH))
        return builder.sitofp(field, _VT)

    return vec(vec), codegen


@intrinsic
def with_half_exponent(typingctx, v):
    """Each lane's sign and significand with the exponent of 0.5: in [0.5, 1) for a positive normal lane."""

    def codegen(context, builder, sig, args):
        bits = builder.bitcast(args[0], _MT)
        kept = builder.and_(bits, ir.Constant(_MT, [~(0x7FF << 52)] * WIDTH))
        return builder.bitcast(builder.or_(kept, ir.Constant(_MT, [0x3FE << 52] * WIDTH)), _VT)

    return vec(vec), codegen


# ---- operators: vec code written as float code (hetswarm.fmath's functions run on both) -----------
# A float beside a vec is splatted first. Each operator is the intrinsic above, so the bits are the
# scalar code's lane by lane.
def as_vec(a):
    return a


@overload(as_vec, jit_options={"cache": True})
def _as_vec(a):
    if isinstance(a, Vec):
        return lambda a: a
    if isinstance(a, (types.Float, types.Integer)):
        return lambda a: splat(float(a))
    return None


def _vec_operator(python_op, op):
    def typer(a, b):
        if not (isinstance(a, Vec) or isinstance(b, Vec)):
            return None
        if all(isinstance(t, (Vec, types.Float, types.Integer)) for t in (a, b)):
            return lambda a, b: op(as_vec(a), as_vec(b))
        return None

    overload(python_op, jit_options={"cache": True})(typer)


for _python_op, _op in (
    (operator.add, add),
    (operator.sub, sub),
    (operator.mul, mul),
    (operator.truediv, div),
    (operator.lt, lt),
    (operator.le, le),
    (operator.gt, gt),
    (operator.ge, ge),
    (operator.eq, eq),
    (operator.ne, ne),
):
    _vec_operator(_python_op, _op)


@overload(operator.neg, jit_options={"cache": True})
def _neg(a):
    return (lambda a: neg(a)) if isinstance(a, Vec) else None


@overload(abs, jit_options={"cache": True})
def _abs(a):
    return (lambda a: absolute(a)) if isinstance(a, Vec) else None


@overload(operator.and_, jit_options={"cache": True})
def _and(a, b):
    return (lambda a, b: both(a, b)) if isinstance(a, Mask) and isinstance(b, Mask) else None


@overload(operator.or_, jit_options={"cache": True})
def _or(a, b):
    return (lambda a, b: either(a, b)) if isinstance(a, Mask) and isinstance(b, Mask) else None


@intrinsic
def fused(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's fma): for the roofline's peak only (`hetswarm.sim.roofline`); the
    model never fuses, since a fused multiply-add rounds once where the scalar code rounds twice."""

    def codegen(context, builder, sig, args):
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_VT, [_VT, _VT, _VT]), f"llvm.fma.v{WIDTH}f64"
        )
        return builder.call(fn, list(args))

    return vec(vec, vec, vec), codegen
