"""A restricted expression language for mechanism files: arithmetic, a few functions, names.

An expression such as ``-0.545 - d/2`` or ``sqrt(L3**2 + l**2 - 2*L3*l*sin(alpha))`` is
parsed once with Python's `ast` module and checked against a whitelist: numbers, the
operators + - * / **, unary + and -, calls of the functions in FUNCTIONS, the constant
``pi`` and names. Anything else (attributes, subscripts, comparisons, lambdas, keyword
arguments, strings...) is refused when the file is loaded; nothing is ever passed to
`eval`. Evaluation walks the checked tree with numpy, so a name bound to an array of
designs (or of configurations) gives an array: one expression serves every design of a
grid at once.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
import math
import operator
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import ParameterError

# Longest expression text accepted: a file's expressions are formulas, not programs.
MAX_EXPRESSION_CHARS = 1000
FUNCTIONS: Mapping[str, Callable[..., Any]] = {
    'sin': np.sin, 'cos': np.cos, 'tan': np.tan, 'asin': np.arcsin, 'acos': np.arccos,
    'atan2': np.arctan2, 'sqrt': np.sqrt, 'abs': np.abs, 'min': np.minimum,
    'max': np.maximum,
}
ARITY = {'atan2': 2, 'min': 2, 'max': 2}
CONSTANTS = {'pi': math.pi}
_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY: dict[type, Callable[[Any], Any]] = {ast.USub: operator.neg, ast.UAdd: operator.pos}


@dataclass(frozen=True)
class Expression:
    """A checked expression of a mechanism file.

    Attributes
    ----------
    text : str
        The expression as written.
    names : frozenset of str
        The names it reads (besides pi and the functions).
    """

    text: str
    names: frozenset[str]
    _tree: ast.expr

    def __call__(self, values: Mapping[str, Any]) -> Any:
        """Evaluate with `values` binding every name (floats or arrays that broadcast)."""
        with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
            return _evaluate(self._tree, values)


def parse_expression(field: str, value: Any, allowed: frozenset[str] | set[str]) -> Expression:
    """Parse and check the expression of a file's field.

    Parameters
    ----------
    field : str
        Where it stands in the file (for the error message), e.g. ``chains[0].base.x``.
    value : str or number
        The expression; a number is taken as it is.
    allowed : set of str
        The names it may read.

    Raises
    ------
    ParameterError
        Naming the field: not a string or number, not a formula of the whitelist, a
        non-finite number, or a name that is not in `allowed`.
    """
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise ParameterError(f'{field}: expected an expression or a number, got {value!r:.60}')
    text = str(value).strip()
    if isinstance(value, (int, float)) and not math.isfinite(value):
        raise ParameterError(f'{field}: {value} is not a finite number')
    if not text or len(text) > MAX_EXPRESSION_CHARS:
        raise ParameterError(f'{field}: an expression of 1 to {MAX_EXPRESSION_CHARS} '
                             'characters is needed')
    try:
        tree = ast.parse(text, mode='eval').body
    except SyntaxError:
        raise ParameterError(f'{field}: {text!r} is not a formula') from None
    names = _check(field, tree)
    unknown = sorted(names - set(allowed))
    if unknown:
        raise ParameterError(f'{field}: {text!r} names unknown parameter(s) '
                             f'{", ".join(unknown)}; known: {", ".join(sorted(allowed))}')
    return Expression(text=text, names=frozenset(names), _tree=tree)


def _check(field: str, node: ast.AST) -> set[str]:
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ParameterError(f'{field}: only numbers may appear as constants')
        if not math.isfinite(node.value):
            raise ParameterError(f'{field}: {node.value} is not a finite number')
        return set()
    if isinstance(node, ast.Name):
        return set() if node.id in CONSTANTS else {node.id}
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _check(field, node.left) | _check(field, node.right)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _check(field, node.operand)
    if isinstance(node, ast.Call):
        name = node.func.id if isinstance(node.func, ast.Name) else ''
        if name not in FUNCTIONS or node.keywords:
            raise ParameterError(f'{field}: unknown function; use {", ".join(FUNCTIONS)}')
        if len(node.args) != ARITY.get(name, 1):
            raise ParameterError(f'{field}: {name} takes {ARITY.get(name, 1)} argument(s)')
        return set().union(*(_check(field, argument) for argument in node.args))
    raise ParameterError(f'{field}: {type(node).__name__} is not allowed in an expression '
                         '(numbers, names, + - * / **, and the functions only)')


def _evaluate(node: ast.AST, values: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Constant):
        # numpy scalars overflow to inf (refused later as non-finite) where floats would raise.
        return np.float64(node.value)  # type: ignore[arg-type]
    if isinstance(node, ast.Name):
        return CONSTANTS[node.id] if node.id in CONSTANTS else values[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_evaluate(node.left, values),
                                      _evaluate(node.right, values))
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_evaluate(node.operand, values))
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    function: Callable[..., Any] = FUNCTIONS[node.func.id]
    return function(*(_evaluate(argument, values) for argument in node.args))
