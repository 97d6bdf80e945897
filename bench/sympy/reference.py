#!/usr/bin/env python3
"""SymPy reference derivation of routh's reduction objects for the bundled models.

    python3 bench/sympy/reference.py MODEL [--generic] [--check ROUTH_BINARY] [--print]

MODEL is a bundled model's name (`beanie`) or its file (`models/beanie.model`).
The models are transcribed by hand from `models/*.model` (see MODELS below);
the derivation follows the project's docs/theory.md (its contract of definitions
and signs) and never reads routh's output
(`--check` only compares against it afterwards).

On stderr the last line is `timing: import=<s> derive=<s>` (seconds, measured
inside this process: importing sympy, and deriving every object after import);
bench/sympy/compare.py reads it.
"""
import sys
import time

_T0 = time.perf_counter()
import sympy as sp  # noqa: E402

_T_IMPORT = time.perf_counter() - _T0

from sympy import sin, cos, pi, Rational  # noqa: E402

HALF = Rational(1, 2)

# --------------------------------------------------------------------------
# Simplifiers ("targeted": chosen per object, see README.md)
# --------------------------------------------------------------------------
GENERIC = False  # --generic: sympy.simplify on every entry instead
STAGES = []  # (label, seconds) per derivation stage, printed with --stages
_last = [0.0]


def stage(label):
    now = time.perf_counter()
    if label is not None:
        STAGES.append((label, now - _last[0]))
    _last[0] = now


def _is_sin_power(e):
    return e.is_Pow and isinstance(e.base, sp.sin) and e.exp.is_Integer and e.exp >= 2


def _sin_power(e):
    k = int(e.exp)
    u = e.base.args[0]
    return sin(u) ** (k % 2) * (1 - cos(u) ** 2) ** (k // 2)


def trig_poly(e):
    """Normal form of a trigonometric polynomial: expand_trig (angle sums to
    products), expand, then sin(u)^2 -> 1 - cos(u)^2 so that every sin has
    degree <= 1. Canonical, so it decides `== 0` exactly."""
    e = sp.expand(sp.expand_trig(e))
    if e.has(sp.sin):
        e = sp.expand(e.replace(_is_sin_power, _sin_power))
    return e


def trig_cancel(e):
    """Rational functions of sin/cos: together, trig_poly on numerator and
    denominator, then cancel (polynomial gcd in sin(r), cos(r), parameters)."""
    n, d = sp.fraction(sp.together(e))
    return sp.cancel(trig_poly(n) / trig_poly(d))


def simp(e, how):
    """Apply the simplifier chosen for an object ('expand', 'cancel',
    'trig_poly', 'trig_cancel'); with --generic always sympy.simplify."""
    if GENERIC:
        return sp.simplify(e)
    if how == "expand":
        return sp.expand(e)
    if how == "cancel":
        return sp.cancel(e)
    if how == "trig_poly":
        return trig_poly(e)
    if how == "trig_cancel":
        return trig_cancel(e)
    raise ValueError(how)


def simp_mat(M, how):
    return M.applyfunc(lambda e: simp(e, how))


def is_zero(e):
    """Exact zero test for the trigonometric-polynomial/rational expressions here."""
    if GENERIC:
        return sp.simplify(e) == 0
    return trig_cancel(e) == 0


def inverse(M, how="trig_cancel"):
    """Inverse through adjugate / determinant, each simplified; None if singular."""
    d = simp(M.det(method="berkowitz"), "trig_poly")
    if is_zero(d):
        return None
    adj = M.adjugate(method="berkowitz")
    return adj.applyfunc(lambda e: simp(e / d, how))


# --------------------------------------------------------------------------
# Groups as data: SE(2), SO(2), R^n
# --------------------------------------------------------------------------
class Group:
    """A planar symmetry group with its tables (docs/theory.md, Setting)."""

    def __init__(self, kind, names):
        self.kind = kind
        self.names = list(names)
        self.dim = len(names)
        if kind == "SE2":
            assert self.dim == 3
        elif kind == "SO2":
            assert self.dim == 1

    def identity(self):
        return [0] * self.dim

    def action(self, h, g, gd):
        """Left action of h on g and its lift to the velocities gd."""
        if self.kind == "SE2":
            a1, a2, al = h
            x, y, th = g
            xd, yd, thd = gd
            return ([a1 + x * cos(al) - y * sin(al), a2 + x * sin(al) + y * cos(al), al + th],
                    [xd * cos(al) - yd * sin(al), xd * sin(al) + yd * cos(al), thd])
        # SO(2), R^n: translations of the coordinates
        return [hi + gi for hi, gi in zip(h, g)], list(gd)

    def reconstruction(self, g, xi):
        """gdot = g xi."""
        if self.kind == "SE2":
            th = g[2]
            return [cos(th) * xi[0] - sin(th) * xi[1], sin(th) * xi[0] + cos(th) * xi[1], xi[2]]
        return list(xi)

    def body_velocity(self, g, gd):
        """xi = g^-1 gdot."""
        if self.kind == "SE2":
            th = g[2]
            return [gd[0] * cos(th) + gd[1] * sin(th), -gd[0] * sin(th) + gd[1] * cos(th), gd[2]]
        return list(gd)

    def bracket(self, xi, eta):
        if self.kind == "SE2":
            return [xi[1] * eta[2] - xi[2] * eta[1], xi[2] * eta[0] - xi[0] * eta[2], 0]
        return [0] * self.dim

    def ad_star(self, xi, p):
        """<ad*_xi p, eta> = <p, [xi, eta]>."""
        if self.kind == "SE2":
            return [xi[2] * p[1], -xi[2] * p[0], xi[1] * p[0] - xi[0] * p[1]]
        return [0] * self.dim

    def spatial_momentum(self, g, p):
        """J = Ad*_{g^-1} p."""
        if self.kind == "SE2":
            x, y, th = g
            jx = cos(th) * p[0] - sin(th) * p[1]
            jy = sin(th) * p[0] + cos(th) * p[1]
            return [jx, jy, p[2] + x * jy - y * jx]
        return list(p)


# --------------------------------------------------------------------------
# Model description (a faithful transcription of a .model file)
# --------------------------------------------------------------------------
class Model:
    def __init__(self, name, group, gnames, shape):
        self.name = name
        self.group = Group(group, gnames)
        self.gnames = list(gnames)
        self.snames = list(shape)
        self.sym = {}
        self.param_defaults = {}
        self.lagrangian = None
        self.rayleigh = None
        self.constraints = []
        self.forms = {}
        self.drives = {s: ("velocity", None) for s in self.snames}
        for n in self.gnames + self.snames:
            self.sym[n] = sp.Symbol(n, real=True)
            self.sym[n + "'"] = sp.Symbol(n + "'", real=True)

    def add_shape(self, name):
        self.snames.append(name)
        self.sym[name] = sp.Symbol(name, real=True)
        self.sym[name + "'"] = sp.Symbol(name + "'", real=True)
        self.drives[name] = ("velocity", None)

    def params(self, **defaults):
        out = []
        for n, v in defaults.items():
            self.sym.setdefault(n, sp.Symbol(n, real=True))
            self.param_defaults[n] = v
            out.append(self.sym[n])
        return out[0] if len(out) == 1 else out

    def q(self, names):
        out = [self.sym[n] for n in names.split()]
        return out[0] if len(out) == 1 else out

    @property
    def coords(self):
        return [self.sym[n] for n in self.gnames + self.snames]

    @property
    def vels(self):
        return [self.sym[n + "'"] for n in self.gnames + self.snames]

    def d(self, c):
        """The velocity of a coordinate: d(x) is x'."""
        return self.sym[c.name + "'"]

    def dt(self, e):
        """Time derivative along the motion (points componentwise)."""
        if isinstance(e, tuple):
            return tuple(self.dt(c) for c in e)
        e = sp.sympify(e)
        return sum((sp.diff(e, c) * v for c, v in zip(self.coords, self.vels)), sp.S.Zero)

    def add_lagrangian(self, e):
        self.lagrangian = e if self.lagrangian is None else self.lagrangian + e

    def add_rayleigh(self, e):
        self.rayleigh = e if self.rayleigh is None else self.rayleigh + e

    def body(self, at, angle=0, mass=0, inertia=0, added_mass=(0, 0, 0)):
        """`body` sugar: 1/2 (M + m_L) v_L^2 + 1/2 (M + m_S) v_S^2 + 1/2 (J + J_r) angle'^2."""
        vx, vy = self.dt(at)
        vl = vx * cos(angle) + vy * sin(angle)
        vs = vy * cos(angle) - vx * sin(angle)
        ml, ms, jr = added_mass
        self.add_lagrangian(HALF * (mass + ml) * vl ** 2 + HALF * (mass + ms) * vs ** 2
                            + HALF * (inertia + jr) * self.dt(angle) ** 2)

    def damping(self, C, w):
        """`damping C on w`: 1/2 C <w, q'>^2."""
        self.add_rayleigh(HALF * C * w ** 2)

    def constraint(self, lhs, rhs=0):
        self.constraints.append(lhs - rhs)

    def drive(self, coord, mode, law=None):
        self.drives[coord] = (mode, law)


def dot(u, v):
    return u[0] * v[0] + u[1] * v[1]


def norm2(u):
    return dot(u, u)


def cross(u, v):
    return u[0] * v[1] - u[1] * v[0]


def rot(a, v):
    return (cos(a) * v[0] - sin(a) * v[1], sin(a) * v[0] + cos(a) * v[1])


def vadd(u, v):
    return (u[0] + v[0], u[1] + v[1])


# --------------------------------------------------------------------------
# The bundled models, one short definition each (models/*.model)
# --------------------------------------------------------------------------
def m_beanie(name="beanie"):
    M = Model(name, "SE2", ["x", "y", "theta"], ["phi"])
    m, l, J_B, J_J = M.params(m=1.0, l=0.5, J_B=0.2, J_J=0.3)
    x, y, theta, phi = M.q("x y theta phi")
    p_f = (x + l * cos(theta), y + l * sin(theta))
    T = HALF * m * norm2(M.dt(p_f)) + HALF * J_J * M.d(theta) ** 2 + HALF * J_B * (M.d(theta) + M.d(phi)) ** 2
    M.add_lagrangian(T)
    M.forms["w_lat"] = sin(theta) * M.d(x) - cos(theta) * M.d(y)
    M.forms["w_long"] = cos(theta) * M.d(x) + sin(theta) * M.d(y)
    M.drive("phi", "velocity")
    return M


def m_beanie_damped_a():
    M = m_beanie("beanie_damped_a")
    C_d, C_b = M.params(C_d=10.0, C_b=10.0)
    M.damping(C_d, M.forms["w_long"])
    M.damping(C_b, M.forms["w_lat"])
    return M


def m_beanie_damped_b():
    M = m_beanie("beanie_damped_b")
    C_b = M.params(C_b=10.0)
    M.damping(C_b, M.forms["w_lat"])
    return M


def m_beanie_damped_c():
    M = m_beanie("beanie_damped_c")
    C_d = M.params(C_d=10.0)
    M.damping(C_d, M.forms["w_long"])
    return M


def m_beanie_nh_a():
    M = m_beanie("beanie_nh_a")
    M.constraint(M.forms["w_lat"])
    M.constraint(M.forms["w_long"])
    return M


def m_chaplygin_beanie(name="chaplygin_beanie"):
    M = m_beanie(name)
    x, y, theta = M.q("x y theta")
    M.constraint(M.d(x) * sin(theta) - M.d(y) * cos(theta), 0)
    return M


def m_beanie_nh_c():
    M = m_beanie("beanie_nh_c")
    M.constraint(M.forms["w_long"])
    return M


def m_chaplygin_beanie_heading_control():
    M = m_chaplygin_beanie("chaplygin_beanie_heading_control")
    k = M.params(k=1.0)
    M.drive("phi", "acceleration", k * M.q("theta"))
    return M


def m_stokes_car(name="stokes_car"):
    M = Model(name, "SE2", ["x", "y", "theta"], ["phi", "nu"])
    l, C_c = M.params(l=1.0, C_c=1.0)
    x, y, theta, phi, nu = M.q("x y theta phi nu")
    p_r = (x, y)
    p_f = (x + l * cos(theta), y + l * sin(theta))
    e_r = rot(theta, (1, 0))
    n_r = rot(theta, (0, 1))
    n_f = rot(theta + phi, (0, 1))
    M.slip_rear = dot(M.dt(p_r), n_r)
    M.slip_front = dot(M.dt(p_f), n_f)
    M.slip_roll = dot(M.dt(p_r), e_r) - M.d(nu)
    M.add_rayleigh(C_c * (M.slip_rear ** 2 + M.slip_front ** 2 + M.slip_roll ** 2))
    M.drive("phi", "velocity")
    M.drive("nu", "velocity")
    M.p_r = p_r
    return M


def m_kinematic_car():
    M = m_stokes_car("kinematic_car")
    M.constraint(M.slip_rear, 0)
    M.constraint(M.slip_front, 0)
    M.constraint(M.slip_roll, 0)
    return M


def m_car_on_ice():
    M = m_stokes_car("car_on_ice")
    m, J_J, J_w, k_p, k_d, theta_d, omega_s, v = M.params(
        m=1.0, J_J=0.1, J_w=0.01, k_p=-0.2, k_d=-0.25, theta_d=1.0, omega_s=20.0, v=1.0)
    theta, phi = M.q("theta phi")
    M.add_lagrangian(HALF * m * norm2(M.dt(M.p_r)) + HALF * J_J * M.d(theta) ** 2
                     + HALF * J_w * (M.d(theta) + M.d(phi)) ** 2)
    phi_ref = k_p * (theta - theta_d) + k_d * M.d(theta)
    M.drive("phi", "acceleration", omega_s ** 2 * (phi_ref - phi) - 2 * omega_s * M.d(phi))
    M.drive("nu", "velocity", v)
    return M


def m_three_link_swimmer():
    M = Model("three_link_swimmer", "R1", ["x"], ["phi", "beta"])
    a, b, c, rho_f, rho_s = M.params(a=1.0, b=1.0, c=1.0, rho_f=1.0, rho_s=1.0)
    x, phi, beta = M.q("x phi beta")
    p_1 = (x, 0)
    p_2 = (x + a + b * cos(phi), b * sin(phi))
    p_3 = (x + a + 2 * b * cos(phi) + c * cos(phi + beta), 2 * b * sin(phi) + c * sin(phi + beta))
    M.body(at=p_1, angle=0,
           mass=rho_s * pi * a ** 2 / 5, inertia=Rational(13, 250) * rho_s * pi * a ** 4,
           added_mass=(rho_f * pi * a ** 2 / 25, rho_f * pi * a ** 2, Rational(72, 625) * rho_f * pi * a ** 4))
    M.body(at=p_2, angle=phi,
           mass=rho_s * pi * b ** 2 / 5, inertia=Rational(13, 250) * rho_s * pi * b ** 4,
           added_mass=(rho_f * pi * b ** 2 / 25, rho_f * pi * b ** 2, Rational(72, 625) * rho_f * pi * b ** 4))
    M.body(at=p_3, angle=phi + beta,
           mass=rho_s * pi * c ** 2 / 5, inertia=Rational(13, 250) * rho_s * pi * c ** 4,
           added_mass=(rho_f * pi * c ** 2 / 25, rho_f * pi * c ** 2, Rational(72, 625) * rho_f * pi * c ** 4))
    M.drive("phi", "velocity")
    M.drive("beta", "velocity")
    return M


def m_chain(n, physics):
    """The chain `routh new chain --links N --physics PHYSICS` writes (unit
    links, the frame on the middle link), term for term: joint angles
    a_i = theta_(i+1) - theta_i, links tail (1) to head (n)."""
    shape = ["a_%d" % i for i in range(1, n)]
    M = Model("chain%d_%s" % (n, physics), "SE2", ["x", "y", "theta"], shape)
    L = [M.params(**{"L_%d" % i: 1.0}) for i in range(1, n + 1)]
    if physics == "rft":
        c, k = M.params(c=1.0, k=2.0)
    elif physics == "ellipse":
        aspect, rho, rho_f = M.params(aspect=Rational(1, 10), rho=1.0, rho_f=1.0)
    else:
        rho = M.params(rho=1.0)
    x, y, theta = M.q("x y theta")
    a = [M.sym[s_] for s_ in shape]
    K = (n + 1) // 2
    head = {K: theta}
    for i in range(K + 1, n + 1):
        head[i] = head[i - 1] + a[i - 2]
    for i in range(K - 1, 0, -1):
        head[i] = head[i + 1] - a[i - 1]
    e = {i: rot(head[i], (1, 0)) for i in range(1, n + 1)}
    d = {K: (0, 0)}
    for i in range(K + 1, n + 1):
        d[i] = vadd(vadd(d[i - 1], (L[i - 2] / 2 * e[i - 1][0], L[i - 2] / 2 * e[i - 1][1])),
                    (L[i - 1] / 2 * e[i][0], L[i - 1] / 2 * e[i][1]))
    for i in range(K - 1, 0, -1):
        d[i] = vadd(vadd(d[i + 1], (-L[i] / 2 * e[i + 1][0], -L[i] / 2 * e[i + 1][1])),
                    (-L[i - 1] / 2 * e[i][0], -L[i - 1] / 2 * e[i][1]))
    for i in range(1, n + 1):
        p_i = (x + d[i][0], y + d[i][1])
        Li = L[i - 1]
        if physics in ("inertial", "wheels"):
            M.body(at=p_i, angle=head[i], mass=rho * Li, inertia=rho * Li ** 3 / 12)
        elif physics == "ellipse":
            M.body(at=p_i, angle=head[i],
                   mass=rho * pi * aspect * Li ** 2 / 4,
                   inertia=rho * pi * aspect * (1 + aspect ** 2) * Li ** 4 / 64,
                   added_mass=(rho_f * pi * aspect ** 2 * Li ** 2 / 4, rho_f * pi * Li ** 2 / 4,
                               rho_f * pi * (1 - aspect ** 2) ** 2 * Li ** 4 / 128))
        else:
            v = M.dt(p_i)
            M.damping(c * Li, dot(v, e[i]))
            M.damping(k * c * Li, cross(e[i], v))
            M.damping(k * c * Li ** 3 / 12, M.dt(head[i]))
    return M


MODELS = {
    "three_link_swimmer": m_three_link_swimmer,
    "beanie": m_beanie,
    "chaplygin_beanie": m_chaplygin_beanie,
    "beanie_nh_a": m_beanie_nh_a,
    "beanie_nh_c": m_beanie_nh_c,
    "chaplygin_beanie_heading_control": m_chaplygin_beanie_heading_control,
    "beanie_damped_a": m_beanie_damped_a,
    "beanie_damped_b": m_beanie_damped_b,
    "beanie_damped_c": m_beanie_damped_c,
    "stokes_car": m_stokes_car,
    "car_on_ice": m_car_on_ice,
    "kinematic_car": m_kinematic_car,
}


# --------------------------------------------------------------------------
# The derivation (docs/theory.md)
# --------------------------------------------------------------------------
def derive(M):
    G = M.group
    n, nm = G.dim, len(M.snames)
    S = M.sym
    g = [S[c] for c in M.gnames]
    gd = [S[c + "'"] for c in M.gnames]
    r = [S[c] for c in M.snames]
    rd = [S[c + "'"] for c in M.snames]
    xi = [sp.Symbol("xi_" + c, real=True) for c in M.gnames]
    for s in xi:
        S[s.name] = s
    out = {"model": M.name, "group": G.kind, "group_coordinates": M.gnames,
           "shape_coordinates": M.snames}
    obj = {}

    stage(None)
    # Invariance: substitute the left action of a symbolic h and its lift.
    h = [sp.Symbol("h_%d" % i, real=True) for i in range(n)]
    hg, hgd = G.action(h, g, gd)
    act = dict(zip(g + gd, hg + hgd))

    def invariant(e):
        return is_zero(e.subs(act, simultaneous=True) - e)

    inv = {"lagrangian": None, "rayleigh": None, "constraints": None}
    if M.lagrangian is not None:
        inv["lagrangian"] = invariant(M.lagrangian)
    if M.rayleigh is not None:
        inv["rayleigh"] = invariant(M.rayleigh)
    if M.constraints:
        inv["constraints"] = all(invariant(w) for w in M.constraints)
    out["invariant"] = inv
    stage("invariance")
    if not all(v is not False for v in inv.values()):
        raise SystemExit("%s: not G-invariant: %s" % (M.name, inv))

    # Reduction: evaluate at g = e with the group velocities written as xi.
    at_e = dict(zip(g + gd, G.identity() + xi))

    def reduce(e):
        return e.subs(at_e, simultaneous=True)

    I_loc = A_mech = B = I_inv = None
    lred = Rred = None
    if M.lagrangian is not None:
        lred = simp(reduce(M.lagrangian), "expand")
        obj["reduced_lagrangian"] = lred
        I_loc = simp_mat(sp.hessian(lred, xi), "trig_poly")
        B = simp_mat(sp.Matrix(n, nm, lambda i, j: sp.diff(lred, xi[i], rd[j])), "trig_poly")
        m_r = simp_mat(sp.hessian(lred, rd), "trig_poly") if nm else sp.zeros(0, 0)
        I_inv = inverse(I_loc)
        A_mech = simp_mat(I_inv * B, "trig_cancel")
        obj["locked_inertia"] = I_loc
        obj["mechanical_connection"] = A_mech
        obj["reduced_shape_metric"] = simp_mat(m_r - B.T * I_inv * B, "trig_cancel")
        mom = [sp.diff(lred, s) for s in xi]
        obj["body_momentum"] = [simp(e, "expand") for e in mom]
        xi_q = G.body_velocity(g, gd)
        p_q = [e.subs(dict(zip(xi, xi_q)), simultaneous=True) for e in mom]
        obj["spatial_momentum"] = [simp(e, "trig_poly") for e in G.spatial_momentum(g, p_q)]
        stage("lagrangian objects")
    V_hess = Cmix = A_st = None
    if M.rayleigh is not None:
        Rred = simp(reduce(M.rayleigh), "expand")
        obj["reduced_rayleigh"] = Rred
        V_hess = simp_mat(sp.hessian(Rred, xi), "trig_poly")
        Cmix = simp_mat(sp.Matrix(n, nm, lambda i, j: sp.diff(Rred, xi[i], rd[j])), "trig_poly")
        obj["viscosity_tensor"] = -V_hess
        V_inv = inverse(V_hess)
        if V_inv is not None:
            A_st = simp_mat(V_inv * Cmix, "trig_cancel")
            obj["stokes_connection"] = A_st
            if I_loc is not None:
                obj["reynolds_tensor"] = simp_mat(I_loc * V_inv, "trig_cancel")
        stage("rayleigh objects")

    # Nonholonomic constraints, in body form omega_g xi + omega_r rdot = 0.
    case = "unconstrained"
    A_nh = F_basis = I_nh = None
    if M.constraints:
        wb = [simp(reduce(w), "expand") for w in M.constraints]
        k = len(wb)
        w_g = simp_mat(sp.Matrix(k, n, lambda i, j: sp.diff(wb[i], xi[j])), "trig_poly")
        w_r = simp_mat(sp.Matrix(k, nm, lambda i, j: sp.diff(wb[i], rd[j])), "trig_poly")
        kernel = [v.applyfunc(lambda e: simp(e, "trig_cancel")) for v in w_g.nullspace(simplify=trig_cancel)]
        if not kernel:
            case = "purely kinematic"
            w_inv = inverse(w_g) if k == n else None
            if w_inv is None:  # more constraints than group directions
                w_inv = inverse(w_g.T * w_g) * w_g.T
            A_nh = simp_mat(w_inv * w_r, "trig_cancel")
        else:
            s = len(kernel)
            F_basis = sp.Matrix.hstack(*kernel)
            # M = [omega_g; F^T I], xi = M^-1 ([-omega_r; -F^T B] rdot + [0; 1] p).
            Mm = sp.Matrix.vstack(w_g, F_basis.T * I_loc)
            Minv = inverse(Mm)
            A_nh = simp_mat(Minv * sp.Matrix.vstack(w_r, F_basis.T * B), "trig_cancel")
            I_nh = simp_mat(Minv * sp.Matrix.vstack(sp.zeros(k, s), sp.eye(s)), "trig_cancel")
            horiz = all(is_zero(e) for e in (w_g * A_mech - w_r))
            case = "horizontal symmetries" if horiz else "general principal bundle"
            obj["constraint_basis"] = F_basis
            obj["momentum_inverse"] = I_nh
        obj["nonholonomic_connection"] = A_nh
    out["case"] = case
    if M.constraints:
        stage("constraint objects")

    # Curvature of every connection, every pair of shape coordinates.
    curv = {}
    for key, A in (("mechanical", A_mech), ("nonholonomic", A_nh), ("stokes", A_st)):
        if A is None or nm < 2:
            continue
        d = {}
        for i in range(nm):
            for j in range(i + 1, nm):
                Ai, Aj = list(A[:, i]), list(A[:, j])
                br = G.bracket(Ai, Aj)
                d["%s,%s" % (M.snames[i], M.snames[j])] = [
                    simp(sp.diff(Aj[c], r[i]) - sp.diff(Ai[c], r[j]) - br[c], "trig_cancel") for c in range(n)]
        curv[key] = d
    obj["curvature"] = curv
    stage("curvatures")

    # Reduced equations of motion.
    state, inputs = list(g), []
    rdot = {}
    accel = {}

    def free_input(c):
        u = sp.Symbol("u_" + c, real=True)
        S[u.name] = u
        inputs.append(u)
        return u

    for c, rs, rv in zip(M.snames, r, rd):
        mode, law = M.drives[c]
        if mode == "velocity":
            rdot[rv] = free_input(c) if law is None else law
        elif mode == "acceleration":
            rdot[rv] = rv
            accel[c] = free_input(c) if law is None else law
        else:
            raise NotImplementedError("drive mode %s" % mode)
    rdv = sp.Matrix([rdot[v] for v in rd])
    if case == "purely kinematic" or (I_loc is None and A_st is not None):
        A = A_nh if case == "purely kinematic" else A_st
        xi_s = list(-A * rdv)
        p_s, pdot = [], []
    elif case == "unconstrained":
        p_s = [sp.Symbol("p_" + c, real=True) for c in M.gnames]
        xi_s = list(-A_mech * rdv + I_inv * sp.Matrix(p_s))
        pdot = G.ad_star(xi_s, p_s)
        if Rred is not None:
            sub = dict(zip(xi + rd, xi_s + list(rdv)))
            pdot = [pdot[i] - sp.diff(Rred, xi[i]).subs(sub, simultaneous=True) for i in range(n)]
    else:
        s = F_basis.shape[1]
        p_s = [sp.Symbol("p_%d" % (a + 1), real=True) for a in range(s)]
        xi_s = list(-A_nh * rdv + I_nh * sp.Matrix(p_s))
        sub = dict(zip(xi + rd, xi_s + list(rdv)))
        mu = [sp.diff(lred, v).subs(sub, simultaneous=True) for v in xi]
        Fb = ([-sp.diff(Rred, v).subs(sub, simultaneous=True) for v in xi] if Rred is not None else [0] * n)
        pdot = []
        for a in range(s):
            f = list(F_basis[:, a])
            br = G.bracket(xi_s, f)
            df = [sum((sp.diff(f[c], r[j]) * rdv[j] for j in range(nm)), sp.S.Zero) for c in range(n)]
            pdot.append(sum((mu[c] * (br[c] + df[c]) + Fb[c] * f[c] for c in range(n)), sp.S.Zero))
    for ps in p_s:
        S[ps.name] = ps
    state += p_s + r + [rd[i] for i, c in enumerate(M.snames) if c in accel]
    gdot = G.reconstruction(g, xi_s)
    vel_sub = dict(zip(gd + rd, gdot + list(rdv)))
    rhs = gdot + list(pdot) + list(rdv)
    for c in M.snames:
        if c in accel:
            rhs.append(sp.sympify(accel[c]).subs(vel_sub, simultaneous=True))
    rhs = [simp(e, "trig_cancel") for e in rhs]
    stage("equations")
    out["objects"] = obj
    out["equations"] = {"state": state, "inputs": inputs, "rhs": rhs}
    return out


# --------------------------------------------------------------------------
# --check: compare with routh numerically
# --------------------------------------------------------------------------
_FUNCS = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "sec": sp.sec, "csc": sp.csc,
          "cot": sp.cot, "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt, "abs": sp.Abs, "pi": sp.pi}


def parse_routh(s, syms):
    import re
    from sympy.parsing.sympy_parser import parse_expr, standard_transformations
    s = re.sub(r"([A-Za-z_]\w*)('+)", lambda m: m.group(1) + "__d" * len(m.group(2)), s)
    s = s.replace("^", "**")
    local = dict(_FUNCS)
    for ident in set(re.findall(r"[A-Za-z_]\w*", s)):
        if ident in _FUNCS:
            continue
        name, primes = ident, 0
        while name.endswith("__d"):
            name, primes = name[:-3], primes + 1
        name += "'" * primes
        local[ident] = syms.get(name) or sp.Symbol(name, real=True)
    return parse_expr(s, local_dict=local, transformations=standard_transformations)


def _flat(v):
    """Flatten a matrix / list / scalar into a list of entries with shape."""
    if v is None:
        return None, None
    if isinstance(v, sp.MatrixBase):
        return list(v), v.shape
    if isinstance(v, (list, tuple)):
        if v and isinstance(v[0], (list, tuple)):
            return [e for row in v for e in row], (len(v), len(v[0]))
        return list(v), (len(v),)
    return [v], ()


def check(M, res, binary, npoints=5, seed=1):
    import json
    import random
    import subprocess
    path = getattr(M, "path", None) or "models/%s.model" % M.name
    proc = subprocess.run([binary, "derive", "--format", "json", path],
                          capture_output=True, text=True, check=True)
    ref = json.loads(proc.stdout)
    S = M.sym
    rng = random.Random(seed)
    points = []
    for _ in range(npoints):
        vals = {}
        for name, sym in S.items():
            if name in M.param_defaults:
                v = M.param_defaults[name] * rng.uniform(0.8, 1.2)
            else:
                v = rng.uniform(-1.0, 1.0)
            vals[sym] = sp.Float(v, 40)
        points.append(vals)

    def ev(e, vals):
        z = sp.sympify(e).evalf(40, subs=vals)
        return complex(z) if z.is_number else None

    def same(mine, theirs):
        for vals in points:
            a, b = ev(mine, vals), ev(theirs, vals)
            if a is None or b is None:
                return False, "not numeric (free symbols %s / %s)" % (
                    sp.sympify(mine).free_symbols, sp.sympify(theirs).free_symbols)
            if abs(a - b) > 1e-9 * max(abs(a), abs(b)) and abs(a - b) > 1e-25:
                return False, "at %s: mine %r, routh %r" % (
                    {k.name: float(v) for k, v in vals.items() if sp.sympify(mine).has(k) or sp.sympify(theirs).has(k)}, a, b)
        return True, ""

    report = []
    absent = []

    def compare(label, mine, theirs_raw):
        if theirs_raw is None and mine is None:
            absent.append(label)
            return
        if theirs_raw is None or mine is None:
            report.append((label, False, "one side is null: mine %s, routh %s" % (
                "null" if mine is None else "set", "null" if theirs_raw is None else "set")))
            return
        me, mshape = _flat(mine)
        th, tshape = _flat(theirs_raw)
        if mshape != tshape:
            report.append((label, False, "shape %s vs routh %s" % (mshape, tshape)))
            return
        for i, (a, b) in enumerate(zip(me, th)):
            ok, why = same(a, parse_routh(b, S))
            if not ok:
                report.append((label, False, "entry %d: %s" % (i, why)))
                return
        report.append((label, True, ""))

    for key in ("lagrangian", "rayleigh", "constraints"):
        a, b = res["invariant"][key], ref["invariant"][key]
        report.append(("invariant." + key, a == b, "" if a == b else "mine %s, routh %s" % (a, b)))
    report.append(("case", res["case"] == ref["case"], "mine %r, routh %r" % (res["case"], ref["case"])))
    robj, mobj = ref["objects"], res["objects"]
    for key in robj:
        if key == "curvature":
            continue
        compare(key, mobj.get(key), robj[key])
    for kind in sorted(set(robj["curvature"]) | set(mobj["curvature"])):
        mine, theirs = mobj["curvature"].get(kind, {}), robj["curvature"].get(kind, {})
        for pair in sorted(set(mine) | set(theirs)):
            compare("curvature.%s(%s)" % (kind, pair), mine.get(pair), theirs.get(pair))
    eq, req = res["equations"], ref["equations"]
    st_ok = [str(s) for s in eq["state"]] == req["state"] and [str(s) for s in eq["inputs"]] == req["inputs"]
    report.append(("equations.state/inputs", st_ok, "" if st_ok else "mine %s %s, routh %s %s" % (
        eq["state"], eq["inputs"], req["state"], req["inputs"])))
    if st_ok:
        for sname, mine, theirs in zip(req["state"], eq["rhs"], req["rhs"]):
            compare("rhs d/dt %s" % sname, mine, theirs)
    nbad = 0
    for label, ok, why in report:
        print("  %-34s %s%s" % (label, "agree" if ok else "DISAGREE", "" if ok else "  " + why))
        nbad += not ok
    if absent:
        print("  absent on both sides: %s" % ", ".join(absent))
    print("check %s: %d/%d objects agree with %s (%d random points, 1e-9 relative)" % (
        M.name, len(report) - nbad, len(report), binary, npoints))
    sys.stdout.flush()
    return nbad == 0


# --------------------------------------------------------------------------
def _print_result(res):
    print("model", res["model"], "  group", res["group"], res["group_coordinates"],
          "  shape", res["shape_coordinates"])
    print("invariant", res["invariant"], "  case", res["case"])
    for k, v in res["objects"].items():
        if k == "curvature":
            for kind, d in v.items():
                for pair, vec in d.items():
                    print("curvature.%s(%s) = %s" % (kind, pair, vec))
        elif isinstance(v, sp.MatrixBase):
            print("%s =" % k)
            for i in range(v.rows):
                print("   ", list(v.row(i)))
        else:
            print("%s = %s" % (k, v))
    eq = res["equations"]
    print("state", eq["state"], " inputs", eq["inputs"])
    for s, e in zip(eq["state"], eq["rhs"]):
        print("  d/dt %s = %s" % (s, e))


def main(argv):
    import argparse
    global GENERIC
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--generic", action="store_true", help="sympy.simplify on every entry")
    ap.add_argument("--check", metavar="ROUTH_BINARY")
    ap.add_argument("--print", action="store_true", dest="print_")
    ap.add_argument("--stages", action="store_true", help="print the time of each derivation stage")
    a = ap.parse_args(argv)
    GENERIC = a.generic
    name = a.model.rsplit("/", 1)[-1]
    if name.endswith(".model"):
        name = name[: -len(".model")]
    import re
    chain = re.fullmatch(r"chain(\d+)_(inertial|rft|ellipse)", name)
    if chain:
        MODELS[name] = lambda: m_chain(int(chain.group(1)), chain.group(2))
    if name not in MODELS:
        raise SystemExit("unknown model %r; known: %s" % (name, ", ".join(MODELS)))
    t1 = time.perf_counter()
    M = MODELS[name]()
    if a.model.endswith(".model"):
        M.path = a.model
    res = derive(M)
    t_derive = time.perf_counter() - t1
    objs = res["objects"]
    names = sorted(k for k, v in objs.items() if v is not None and k != "curvature")
    ncurv = sum(len(d) for d in objs["curvature"].values())
    print("%s: %s, case %s; %d objects (%s), %d curvatures, %d equations [%s]" % (
        name, res["group"], res["case"], len(names), ", ".join(names), ncurv,
        len(res["equations"]["rhs"]), "generic simplify" if GENERIC else "targeted"))
    if a.print_:
        _print_result(res)
    if a.stages:
        for label, dt in STAGES:
            print("  stage %-20s %.3f s" % (label, dt))
    ok = True
    if a.check:
        ok = check(M, res, a.check)
    print("timing: import=%.4f derive=%.4f" % (_T_IMPORT, t_derive), file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
