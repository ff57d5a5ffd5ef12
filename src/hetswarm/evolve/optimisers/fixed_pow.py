"""Powers and logarithms in pycma with the same bits on every machine (SPEC §9).

pycma writes its constants and updates with Python's `**` (`(c1 / c1a)**0.5`, `N**0.5`,
`mueff**-1`, the option strings such as `'1 + 2 * max(0, ((mueff-1)/(N+1))**0.5 - 1) + cs'`) and
its recombination weights with `math.log`. For floats, `**` is the C library's `pow`, whose last
bit differs between builds (glibc's FMA and SSE2 builds, macOS's, Windows'): on a CPU without FMA,
CMA-ES's covariance matrix parted from the FMA machine's at generation 98 of the cross-CPU probe,
where `(c1 / c1a)**0.5` is taken (tests/test_cross_cpu.py).

`install()` gives the pycma modules on hetswarm's path (and pyribs' pycma wrapper) the same
functions with every `**` replaced by `power(a, b)` below, their option strings evaluated the
same way, and `math.log` / `math.exp` replaced by `hetswarm.fmath`'s. The functions are compiled
from pycma's own installed source, read at run time (nothing of pycma is copied into hetswarm);
only what the power operator and those two calls compute changes, by an ulp or so. `power` is
exact where the result is (integers, 1, 0, the special values) and is `sqrt` for an exponent of
0.5 and x·x for 2, as numpy computes those two for arrays; any other exponent goes through
`fmath` (y·log x, then exp, within ≈ (|y·ln x| + 4) ulp; integral exponents up to 64 by repeated
squaring). Python's overflow error and its complex results for a negative base are kept.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import math
import threading
import types

import numpy as np

from hetswarm import fmath

MODULES = (
    "cma.evolution_strategy",
    "cma.sampler",
    "cma.sigma_adaptation",
    "cma.recombination_weights",
    "cma.options_parameters",
    "cma.transformations",
    "cma.boundary_handler",
    "cma.utilities.utils",
    "cma.utilities.math",
    "ribs.emitters.opt._pycma_es",
)
NAME = "_hetswarm_power"  # the name `**` becomes in the rewritten functions' globals


def _integral(y: float) -> bool:
    return math.isfinite(y) and y == math.floor(y) and abs(y) <= 64


def _by_squaring(x: float, n: int) -> float:
    result, base, k = 1.0, (1.0 / x if n < 0 else x), abs(n)
    while k:
        if k & 1:
            result *= base
        base *= base
        k >>= 1
    return result


def _float_power(x: float, y: float) -> float:
    if y == 0.0 or x == 1.0:
        return 1.0
    if y == 1.0:
        return x
    if y == 2.0:
        return x * x
    if not (math.isfinite(x) and math.isfinite(y)) or x == 0.0:
        return x**y  # the special values: exact in every C library
    if y == 0.5 and x > 0.0:
        return math.sqrt(x)  # correctly rounded
    if _integral(y):
        return _by_squaring(x, int(y))
    if x < 0.0:
        return x**y  # a complex number in Python, never a rounding question
    return fmath.exp(y * fmath.log(x))


def _array_power(a, b):
    x, y = np.asarray(a), np.asarray(b)
    if x.dtype.kind in "biu" and y.dtype.kind in "biu":
        return x**y  # integers: exact
    if y.ndim == 0 and float(y) in (0.5, 2.0, 1.0, -1.0, 0.0):
        return x**y  # numpy's own: sqrt, square, copy, reciprocal, ones (correctly rounded)
    xf, yf = np.broadcast_arrays(x.astype(np.float64), y.astype(np.float64))
    out = np.array([_float_power(float(u), float(v)) for u, v in zip(xf.ravel(), yf.ravel(), strict=True)])
    return out.reshape(xf.shape)


def power(a, b):
    """a ** b, with the same bits on every machine where a float is involved."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return _array_power(a, b)
    numbers = (int, float, np.integer, np.floating)
    if not (isinstance(a, numbers) and isinstance(b, numbers)) or isinstance(a, bool) or isinstance(b, bool):
        return a**b  # complex numbers, objects with their own __pow__
    if isinstance(a, (int, np.integer)) and isinstance(b, (int, np.integer)) and b >= 0:
        return a**b  # an exact integer
    result = _float_power(float(a), float(b))
    if isinstance(a, np.floating) or isinstance(b, np.floating):
        return np.float64(result)  # numpy's scalars overflow to inf
    if isinstance(result, float) and math.isinf(result) and math.isfinite(a) and math.isfinite(b) and a != 0:
        raise OverflowError(34, "Numerical result out of range")  # as Python's float ** does
    return result


class _Power(ast.NodeTransformer):
    """`a ** b` → `_hetswarm_power(a, b)`; `a **= b` → `a = _hetswarm_power(a, b)`."""

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if not isinstance(node.op, ast.Pow):
            return node
        call = ast.Call(func=ast.Name(NAME, ast.Load()), args=[node.left, node.right], keywords=[])
        return ast.copy_location(call, node)

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        if not isinstance(node.op, ast.Pow) or not isinstance(node.target, ast.Name):
            return node
        value = ast.Call(func=ast.Name(NAME, ast.Load()), args=[ast.Name(node.target.id, ast.Load()), node.value])
        value.keywords = []
        return ast.copy_location(ast.Assign(targets=[node.target], value=value), node)


def _uses_power(node: ast.AST) -> bool:
    return any(isinstance(n, (ast.BinOp, ast.AugAssign)) and isinstance(n.op, ast.Pow) for n in ast.walk(node))


def evaluate(source, globals_=None, locals_=None):
    """`eval` for pycma's option strings, with `**` as `power`."""
    if not isinstance(source, str):
        return eval(source, globals_, locals_)  # noqa: S307 (pycma's own eval, of its own option values)
    tree = ast.fix_missing_locations(_Power().visit(ast.parse(source.strip(), mode="eval")))
    scope = dict(globals_ if globals_ is not None else {})
    scope[NAME] = power
    return eval(compile(tree, "<pycma option>", "eval"), scope, locals_)  # noqa: S307


class _Math(types.ModuleType):
    """`math`, with log and exp from hetswarm.fmath."""

    def __init__(self):
        super().__init__("math")
        self.__dict__.update(log=fmath.log, exp=fmath.exp, pow=power)

    def __getattr__(self, name):
        return getattr(math, name)


def _rewrite(module: types.ModuleType) -> int:
    """Every function and method of `module` that uses `**`, compiled again with `power`; how many.

    A module installed without its source (bytecode only) is left as it is: 0."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return 0
    module.__dict__[NAME] = power
    done = 0
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _uses_power(node):
            done += _replace(module, node, owner=None)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and _uses_power(item):
                    done += _replace(module, item, owner=node.name)
    return done


def _replace(module: types.ModuleType, node: ast.AST, owner: str | None) -> int:
    target = module if owner is None else module.__dict__.get(owner)
    if target is None or (owner is not None and node.name not in vars(target)):
        return 0
    body = _Power().visit(node)
    if owner is not None:  # compiled inside a class of the same name: private names mangle as before
        body = ast.ClassDef(name=owner, bases=[], keywords=[], body=[body], decorator_list=[])
        if "type_params" in ast.ClassDef._fields:  # Python ≥ 3.12
            body.type_params = []
    code = compile(ast.fix_missing_locations(ast.Module(body=[body], type_ignores=[])), module.__file__, "exec")
    scope: dict = {}
    try:
        exec(code, module.__dict__, scope)  # noqa: S102 (pycma's own source, with ** as power)
    except Exception:  # noqa: BLE001 (a decorator that needs its class body: the original stays)
        return 0
    made = scope[node.name] if owner is None else vars(scope[owner])[node.name]
    setattr(target, node.name, made)
    return 1


_lock = threading.Lock()
_done: dict[str, int] = {}


def install() -> dict[str, int]:
    """Rewrite the installed modules of MODULES once per process; module → functions rewritten."""
    with _lock:
        for name in MODULES:
            if name in _done:
                continue
            try:
                module = importlib.import_module(name)
            except ImportError:
                continue
            _done[name] = _rewrite(module)
            if "math" in module.__dict__ and module.__dict__["math"] is math:
                module.__dict__["math"] = _Math()
            if name == "cma.options_parameters":
                module.__dict__["eval"] = evaluate  # the option strings (its `eval` calls)
        return dict(_done)
