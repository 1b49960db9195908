"""Generate a vectorised NumPy function from a CasADi ``SX`` function (internal).

Why hand-written: CasADi's own batched evaluation (``Function.map``) pays a
per-call marshalling cost between NumPy and ``DM`` that dominates for the small
models here (thousands of plants, a few dozen operations each); CasADi offers
C code generation, but that needs a compiler at run time.  This module walks the
instruction list of an ``SX`` function (the physics stays written once, in
CasADi) and emits straight-line NumPy code that evaluates it on arrays of N
points at once.  Agreement with CasADi to 1e-12 is a test.
"""

import casadi as ca
import numpy as np

from .exceptions import FerlValueError

_BINARY = {
    ca.OP_ADD: "({a} + {b})",
    ca.OP_SUB: "({a} - {b})",
    ca.OP_MUL: "({a} * {b})",
    ca.OP_DIV: "({a} / {b})",
    ca.OP_POW: "np.power({a}, {b})",
    ca.OP_CONSTPOW: "np.power({a}, {b})",
    ca.OP_ATAN2: "np.arctan2({a}, {b})",
    ca.OP_FMIN: "np.minimum({a}, {b})",
    ca.OP_FMAX: "np.maximum({a}, {b})",
    ca.OP_LT: "(({a}) < ({b})) * 1.0",
    ca.OP_LE: "(({a}) <= ({b})) * 1.0",
    ca.OP_EQ: "(({a}) == ({b})) * 1.0",
    ca.OP_NE: "(({a}) != ({b})) * 1.0",
    ca.OP_AND: "np.logical_and({a}, {b}) * 1.0",
    ca.OP_OR: "np.logical_or({a}, {b}) * 1.0",
    ca.OP_FMOD: "np.fmod({a}, {b})",
    ca.OP_REMAINDER: "np.remainder({a}, {b})",
    ca.OP_COPYSIGN: "np.copysign({a}, {b})",
    ca.OP_IF_ELSE_ZERO: "np.where({a} != 0, {b}, 0.0)",
    ca.OP_HYPOT: "np.hypot({a}, {b})",
}
_UNARY = {
    ca.OP_NEG: "(-{a})",
    ca.OP_EXP: "np.exp({a})",
    ca.OP_LOG: "np.log({a})",
    ca.OP_SQRT: "np.sqrt({a})",
    ca.OP_SQ: "({a} * {a})",
    ca.OP_TWICE: "(2.0 * {a})",
    ca.OP_SIN: "np.sin({a})",
    ca.OP_COS: "np.cos({a})",
    ca.OP_TAN: "np.tan({a})",
    ca.OP_ASIN: "np.arcsin({a})",
    ca.OP_ACOS: "np.arccos({a})",
    ca.OP_ATAN: "np.arctan({a})",
    ca.OP_SINH: "np.sinh({a})",
    ca.OP_COSH: "np.cosh({a})",
    ca.OP_TANH: "np.tanh({a})",
    ca.OP_ASINH: "np.arcsinh({a})",
    ca.OP_ACOSH: "np.arccosh({a})",
    ca.OP_ATANH: "np.arctanh({a})",
    ca.OP_FABS: "np.abs({a})",
    ca.OP_SIGN: "np.sign({a})",
    ca.OP_FLOOR: "np.floor({a})",
    ca.OP_CEIL: "np.ceil({a})",
    ca.OP_NOT: "np.logical_not({a}) * 1.0",
    ca.OP_INV: "(1.0 / {a})",
    ca.OP_EXPM1: "np.expm1({a})",
    ca.OP_LOG1P: "np.log1p({a})",
}


def _constant(value):
    """Source text of a float constant (``nan`` and ``inf`` spelt through ``np``)."""
    value = float(value)
    if np.isnan(value):
        return "np.nan"
    if np.isinf(value):
        return "np.inf" if value > 0 else "(-np.inf)"
    return repr(value)


def numpy_source(fun, name="f"):
    """Python source of a NumPy function equivalent to the SX function ``fun``.

    The generated function takes one array per CasADi input, each of shape
    ``(n_i, N)`` (rows are the input's nonzeros, columns the N points) and
    returns a list of arrays of shape ``(n_o, N)``.
    """
    if not fun.is_a("SXFunction"):
        fun = fun.expand()
    sym_in = fun.sx_in()
    # dense outputs: every row of the result is written, structural zeros included
    fun = ca.Function(fun.name(), sym_in, [ca.densify(o) for o in fun.call(sym_in)])
    args = [f"in{i}" for i in range(fun.n_in())]
    lines = [f"def {name}({', '.join(args)}):"]
    lines.append(f"    _n = {args[0]}.shape[1]" if args else "    _n = 1")
    for k in range(fun.n_out()):
        lines.append(f"    out{k} = np.empty(({fun.nnz_out(k)}, _n))")
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        i = fun.instruction_input(k)
        o = fun.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"    w{o[0]} = in{i[0]}[{i[1]}]")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    out{o[0]}[{o[1]}] = w{i[0]}")
        elif op == ca.OP_CONST:
            lines.append(f"    w{o[0]} = {_constant(fun.instruction_constant(k))}")
        elif op == ca.OP_ASSIGN:
            lines.append(f"    w{o[0]} = w{i[0]}")
        elif op in _UNARY:
            lines.append(f"    w{o[0]} = " + _UNARY[op].format(a=f"w{i[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{o[0]} = " + _BINARY[op].format(a=f"w{i[0]}", b=f"w{i[1]}"))
        else:
            raise FerlValueError(
                f"CasADi operation code {op} in {fun.name()!r} has no NumPy translation; "
                "supported: elementary arithmetic and functions"
            )
    lines.append(f"    return [{', '.join(f'out{k}' for k in range(fun.n_out()))}]")
    return "\n".join(lines) + "\n"


def numpy_function(fun, name="f"):
    """Compile :func:`numpy_source` of ``fun`` into a callable.

    The source is generated here from a CasADi graph built in this process;
    nothing read from a file is ever executed.
    """
    src = numpy_source(fun, name)
    namespace = {"np": np}
    code = compile(src, f"<ferl_ctrl generated {fun.name()}>", "exec")
    exec(code, namespace)  # noqa: S102 - our own generated straight-line arithmetic
    f = namespace[name]
    f.__doc__ = f"NumPy translation of CasADi function {fun.name()!r}."
    f.source = src
    return f
