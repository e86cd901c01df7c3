"""Exercise 1 checks: the student's fixed-point kinematics (kinematics.py).

Against the float kinematics (`forcetrace.arm.kinematics`, eqs 11-69) on POSES seeded poses across
the tracing workspace, within the error bound of the paper's arithmetic itself (what the
reference fixed-point code, `forcetrace.fixedpoint`, achieves on the same poses, plus one LSB):
a student's arithmetic may differ from the reference in rounding, never by more than that.
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from functools import cache
from types import ModuleType
from typing import Any

import numpy as np

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, forward as float_forward, inverse as float_inverse
from forcetrace.errors import ForcetraceError
from forcetrace.fixedpoint import fixed_kinematics as reference
from forcetrace.lab.sandbox import CheckResult, CheckSpec, Context, last_line

POSES = 1000
"""Seeded poses each of forward and inverse is checked on."""

SEED = 8708
"""The poses' seed (the same for every student)."""

STUDENT_FUNCTIONS = ("mul", "div", "sin_fixed", "cos_fixed", "atan2_fixed", "isqrt", "forward", "inverse")
"""The functions the student writes (checked for integer-only arithmetic)."""

WORKSPACE_BOX_M = ((0.15, 0.45), (-0.25, 0.25), (-0.01, 0.12))
"""Where the poses are drawn: x, y, z ranges [m] in the base frame (the table and above it)."""


@cache
def poses() -> tuple[np.ndarray, np.ndarray]:
    """POSES reachable points [0.1 mm] (n, 3) and the reference joint angles [1e-4 rad] (n, 5)."""
    rng = np.random.default_rng(SEED)
    points: list[np.ndarray] = []
    angles: list[np.ndarray] = []
    while len(points) < POSES:
        p = np.array([round(rng.uniform(lo, hi) * 1e4) for lo, hi in WORKSPACE_BOX_M], dtype=np.int64)
        try:
            q = reference.inverse(p)
            float_inverse(p / 1e4, DEFAULT_GEOMETRY)
        except ForcetraceError:
            continue
        points.append(p)
        angles.append(q)
    return np.array(points), np.array(angles)


@cache
def bounds_lsb() -> tuple[float, float]:
    """The paper arithmetic's own error bound on the poses, +1 LSB: forward [0.1 mm] (per
    coordinate) and inverse [1e-4 rad] (per joint), from the reference fixed-point code."""
    p, q = poses()
    fwd = np.abs(reference.forward(q) - float_forward(q / 1e4, DEFAULT_GEOMETRY) * 1e4).max()
    inv = np.abs(reference.inverse(p) - float_inverse(p / 1e4, DEFAULT_GEOMETRY) * 1e4).max()
    return float(math.ceil(fwd)) + 1.0, float(math.ceil(inv)) + 1.0


def _fn(kin: ModuleType, name: str) -> Any:
    fn = getattr(kin, name, None)
    if not callable(fn):
        raise AttributeError(f"kinematics.py has no function {name}()")
    return fn


def _raises(kin: ModuleType, error: str, fn: Any, *args: int) -> bool:
    try:
        fn(*args)
    except NotImplementedError:
        raise
    except Exception as raised:
        kind = getattr(kin, error, None)
        return isinstance(kind, type) and isinstance(raised, kind)
    return False


def check_mul_div(ctx: Context) -> CheckResult:
    """mul and div: the paper's order, truncation toward zero, Overflow past 16 bits."""
    kin = ctx.student("kinematics")
    mul, div = _fn(kin, "mul"), _fn(kin, "div")
    for y, z in ((3, 5000), (-3, 5000), (3, -5000), (-7, -7000), (32767, 10000), (1000, 1000), (2200, 9999)):
        want, got = reference.mul(y, z), mul(y, z)
        if got != want:
            return False, f"mul({y}, {z}) is {got!r}, should be {want} = trunc({y}*{z}/SCALE) (toward zero, as C)"
    for w, x in ((1, 3), (-1, 3), (1, -3), (2200, 2200), (1200, 2200), (-5, 7)):
        want, got = reference.div(w, x), div(w, x)
        if got != want:
            return False, f"div({w}, {x}) is {got!r}, should be {want} = trunc({w}*SCALE/{x})"
    for name, fn, args in (("mul", mul, (30000, 30000)), ("div", div, (4, 1)), ("div", div, (1, 0))):
        if not _raises(kin, "Overflow", fn, *args):
            return False, f"{name}{args} must raise Overflow (the result does not fit 16 bits, or x = 0)"
    return True, ""


def check_sin_cos(ctx: Context) -> CheckResult:
    """sin_fixed and cos_fixed within 1 LSB on angles from -7 rad to 7 rad."""
    kin = ctx.student("kinematics")
    sin, cos = _fn(kin, "sin_fixed"), _fn(kin, "cos_fixed")
    for a in [*range(-70000, 70001, 37), 0, 15708, 31416, 47124, 62832, -15708, -31416]:
        for name, fn, exact in (("sin_fixed", sin, math.sin), ("cos_fixed", cos, math.cos)):
            got = fn(a)
            want = exact(a / 1e4) * 1e4
            if not isinstance(got, int) or abs(got - want) > 1.0:
                return False, (f"{name}({a}) is {got!r}, should be {round(want)} "
                               f"({name[:3]}({a / 1e4:.4f} rad) * SCALE, within 1 LSB)")
    return True, ""


def check_atan2(ctx: Context) -> CheckResult:
    """atan2_fixed within 1 LSB over all four quadrants, the axes and 32-bit inputs."""
    kin = ctx.student("kinematics")
    atan2 = _fn(kin, "atan2_fixed")
    rng = np.random.default_rng(SEED + 1)
    cases = [(0, 0), (0, 1), (0, -1), (1, 0), (-1, 0), (5, 5), (-5, 5), (5, -5), (-5, -5), (2**31 - 1, 1),
             (-(2**31), -(2**31))]
    for _ in range(2000):
        scale = int(2 ** rng.integers(1, 31))
        cases.append((int(rng.integers(-scale, scale)), int(rng.integers(-scale, scale))))
    for y, x in cases:
        got = atan2(y, x)
        want = math.atan2(y, x) * 1e4 if (y, x) != (0, 0) else 0.0
        if not isinstance(got, int) or abs(got - want) > 1.0:
            return False, (f"atan2_fixed({y}, {x}) is {got!r}, should be {round(want)} [1e-4 rad] within "
                           "1 LSB (check the octant: steep, x < 0, y < 0)")
    return True, ""


def check_isqrt(ctx: Context) -> CheckResult:
    """isqrt: the exact floor on squares, their neighbours and random 32-bit numbers."""
    kin = ctx.student("kinematics")
    isqrt = _fn(kin, "isqrt")
    rng = np.random.default_rng(SEED + 2)
    cases = [0, 1, 2, 3, 4, 15, 16, 17, 2**31 - 1, 46340**2, 46340**2 - 1]
    cases += [int(v) for v in rng.integers(0, 2**31 - 1, 500)]
    cases += [int(r) ** 2 + d for r in rng.integers(1, 46340, 200) for d in (-1, 0, 1)]
    for n in cases:
        got = isqrt(n)
        if got != math.isqrt(n):
            return False, f"isqrt({n}) is {got!r}, should be floor(sqrt({n})) = {math.isqrt(n)}"
    if not _raises(kin, "Overflow", isqrt, -1):
        return False, "isqrt(-1) must raise Overflow"
    return True, ""


def check_forward(ctx: Context) -> CheckResult:
    """forward on the seeded poses, within the paper arithmetic's bound per coordinate."""
    kin = ctx.student("kinematics")
    forward = _fn(kin, "forward")
    bound = bounds_lsb()[0]
    _, q = poses()
    exact = float_forward(q / 1e4, DEFAULT_GEOMETRY) * 1e4
    for angles, want in zip(q, exact, strict=True):
        args = tuple(int(v) for v in angles)
        try:
            got = forward(args)
        except NotImplementedError:
            raise
        except Exception as error:
            return False, f"forward({args}) raised {last_line(error)}"
        bad = _tuple_error(got, want, 3, bound)
        if bad is not None:
            return False, (f"forward({args}) is {got!r}; the exact position is "
                           f"({', '.join(f'{v / 1e4:.4f}' for v in want)}) m: {bad} (eqs 11-14, bound {bound:g} LSB)")
    return True, ""


def check_inverse(ctx: Context) -> CheckResult:
    """inverse on the seeded poses, within the paper arithmetic's bound per joint."""
    kin = ctx.student("kinematics")
    inverse = _fn(kin, "inverse")
    bound = bounds_lsb()[1]
    p, _ = poses()
    exact = float_inverse(p / 1e4, DEFAULT_GEOMETRY) * 1e4
    for point, want in zip(p, exact, strict=True):
        args = tuple(int(v) for v in point)
        try:
            got = inverse(args)
        except NotImplementedError:
            raise
        except Exception as error:
            where = ", ".join(f"{v / 1e4:.4f}" for v in args)
            return False, f"for ({where}) m inverse raised {last_line(error)}; the point is reachable"
        bad = _tuple_error(got, want, 5, bound)
        if bad is None:
            continue
        where = ", ".join(f"{v / 1e4:.4f}" for v in args)
        if isinstance(got, tuple) and len(got) == 5:
            joint = int(np.argmax([abs(g - w) if isinstance(g, int) else math.inf for g, w in zip(got, want)]))
            kind = "elbow-up solution" if joint == 2 else "solution"
            return False, (f"for ({where}) m your theta{joint + 1} is {math.degrees(got[joint] / 1e4):+.1f} deg, "
                           f"the {kind} is {math.degrees(want[joint] / 1e4):+.1f} deg (bound {bound:g} LSB = "
                           f"{bound * 1e-4:.4f} rad)")
        return False, f"inverse({args}) is {got!r}: {bad}"
    return True, ""


def _tuple_error(got: Any, want: np.ndarray, size: int, bound: float) -> str | None:
    if not isinstance(got, tuple) or len(got) != size:
        return f"should be a tuple of {size} ints"
    if not all(type(v) is int for v in got):
        return "should hold plain ints only"
    error = float(np.max(np.abs(np.array(got) - want)))
    return None if error <= bound else f"off by {error:.1f} LSB"


UNREACHABLE_POINTS = ((6000, 0, 200, "beyond the arm's reach, |C3| > 1"),
                      (4420, 0, 1100, "just beyond the arm's reach, |C3| = 1.02"),
                      (0, 0, 7000, "straight above the waist, beyond reach, |C3| > 1"),
                      (-3000, 500, 200, "behind the robot: theta1 past the waist's limit"),
                      (500, 0, 1100, "folded: theta3 past the elbow's limit"))
"""Points inverse must refuse with Unreachable [0.1 mm], and why."""


def check_unreachable(ctx: Context) -> CheckResult:
    """inverse refuses points out of reach or past a joint limit with Unreachable."""
    kin = ctx.student("kinematics")
    inverse = _fn(kin, "inverse")
    for x, y, z, why in UNREACHABLE_POINTS:
        try:
            got = inverse((x, y, z))
        except NotImplementedError:
            raise
        except Exception as error:
            kind = getattr(kin, "Unreachable", None)
            if isinstance(kind, type) and isinstance(error, kind):
                continue
            return False, (f"inverse(({x}, {y}, {z})) raised {type(error).__name__}: {error}; "
                           f"it is {why}: raise Unreachable")
        return False, f"inverse(({x}, {y}, {z})) returned {got!r}; it is {why}: raise Unreachable"
    return True, ""


def check_integer_only(ctx: Context) -> CheckResult:
    """No float, '/', float() or math in the functions written; every result a plain int."""
    kin = ctx.student("kinematics")
    for name in STUDENT_FUNCTIONS:
        problem = float_use(_fn(kin, name))
        if problem is not None:
            return False, f"{name}: {problem}; use integers only (// or tdiv, scaled by SCALE)"
    p, q = poses()
    for point, angles in zip(p[:50], q[:50], strict=True):
        for name, value in (("forward", kin.forward(tuple(int(v) for v in angles))),
                            ("inverse", kin.inverse(tuple(int(v) for v in point)))):
            if not isinstance(value, tuple) or not all(type(v) is int for v in value):
                return False, f"{name} returned {value!r}: every element must be a plain int"
    return True, ""


def float_use(fn: Any) -> str | None:
    """The first float operation in the source of `fn`, or None."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    except (OSError, TypeError, SyntaxError):
        return "its source cannot be read"
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.Constant) and isinstance(node.value, (float, complex)):
            return f"float literal {node.value!r} (line {line} of the function)"
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.Div):
            return f"true division '/' (line {line} of the function)"
        if isinstance(node, ast.Name) and node.id in ("float", "math", "numpy", "np", "round", "divmod_float"):
            return f"uses {node.id} (line {line} of the function)"
    return None


CHECKS = (
    CheckSpec("mul and div", 1, check_mul_div, 10),
    CheckSpec("sin and cos", 1, check_sin_cos, 10),
    CheckSpec("atan2", 1, check_atan2, 10),
    CheckSpec("isqrt", 1, check_isqrt, 10),
    CheckSpec("forward", 2, check_forward, 20),
    CheckSpec("inverse", 2, check_inverse, 20),
    CheckSpec("unreachable refused", 1, check_unreachable, 10),
    CheckSpec("integer-only arithmetic", 1, check_integer_only, 20),
)
"""The kinematics exercise: 10 points."""
