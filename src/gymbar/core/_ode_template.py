# Numerical core appended by gymbar.core.codegen to every generated model module.
# It is *not* imported on its own: the names NQ, NCH, IDX_*, mass_forcing(), bar_rest() and
# outputs() are defined by the generated code above it.  Everything is compiled by numba and
# cached on disk next to the generated file.
#
# State x = [q (NQ), u (NQ)].  Input channels are piecewise polynomials (scipy PPoly layout:
# breaks pp_x[nb], coefficients pp_c[k+1, nb-1, NCH], highest power first) giving for each channel
# its value, first and second derivative: s = [values (NCH), d/dt (NCH), d2/dt2 (NCH)].


@njit(cache=True)
def eval_inputs(t, pp_x, pp_c, s):
    if NCH == 0:
        return
    nb = pp_x.shape[0]
    i = np.searchsorted(pp_x, t, side="right") - 1
    if i < 0:
        i = 0
    elif i > nb - 2:
        i = nb - 2
    dt = t - pp_x[i]
    k = pp_c.shape[0] - 1
    for j in range(NCH):
        v = 0.0
        d1 = 0.0
        d2 = 0.0
        for m in range(k + 1):
            c = pp_c[m, i, j]
            d2 = d2 * dt + 2.0 * d1
            d1 = d1 * dt + v
            v = v * dt + c
        s[j] = v
        s[NCH + j] = d1
        s[2 * NCH + j] = d2


@njit(cache=True)
def cholesky_solve2(M, b1, b2, n):
    """Solve M y = b for two right-hand sides in place (M symmetric positive definite, overwritten)."""
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            v = M[i, j]
            for k in range(j):
                v -= M[i, k] * M[j, k]
            M[i, j] = v / d
    for b in (b1, b2):
        for i in range(n):
            v = b[i]
            for k in range(i):
                v -= M[i, k] * b[k]
            b[i] = v / M[i, i]
        for i in range(n - 1, -1, -1):
            v = b[i]
            for k in range(i + 1, n):
                v -= M[k, i] * b[k]
            b[i] = v / M[i, i]


@njit(cache=True)
def accelerations(x, s, p, ud):
    """u' for state x and inputs s; returns (N, tau_f): contact-force magnitude and friction torque.

    The friction torque tau_f = -mu r N tanh(theta_a'/eps) depends on N, which depends on the
    accelerations.  With a0 = M^-1 f(tau_f=0) and a1 = M^-1 df/dtau_f the hand load on the bar is
    F = F0 + F1 tau_f; N = |F| is the positive root of a quadratic, solved exactly.
    """
    M = np.empty((NQ, NQ))
    f0 = np.empty(NQ)
    fb = np.empty(NQ)
    mass_forcing(x, s, p, M, f0, fb)
    cholesky_solve2(M, f0, fb, NQ)
    rest = np.empty(3)
    bar_rest(x, s, p, rest)
    F0x = rest[2] * f0[0] + rest[0]
    F0y = rest[2] * f0[1] + rest[1]
    F1x = rest[2] * fb[0]
    F1y = rest[2] * fb[1]
    beta = p[IDX_MU] * p[IDX_R] * math.tanh(x[NQ + IDX_THETA] / p[IDX_EPS])
    F00 = F0x * F0x + F0y * F0y
    a = 1.0 - beta * beta * (F1x * F1x + F1y * F1y)
    b = 2.0 * beta * (F0x * F1x + F0y * F1y)
    disc = math.sqrt(b * b + 4.0 * a * F00)
    if b >= 0.0:
        N = 2.0 * F00 / (b + disc) if F00 > 0.0 else 0.0
    else:
        N = (disc - b) / (2.0 * a)
    tau = -beta * N
    for i in range(NQ):
        ud[i] = f0[i] + fb[i] * tau
    return N, tau


@njit(cache=True)
def rhs(t, x, pp_x, pp_c, p, dx, s):
    eval_inputs(t, pp_x, pp_c, s)
    for i in range(NQ):
        dx[i] = x[NQ + i]
    ud = dx[NQ:]
    accelerations(x, s, p, ud)


# Dormand-Prince 5(4) coefficients (the pair scipy's RK45 uses).
_C = np.array([0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0])
# Row 6 is the 5th-order weights b: the last stage is evaluated at the new solution (FSAL).
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
])
_E = np.array([-71.0 / 57600.0, 0.0, 71.0 / 16695.0, -71.0 / 1920.0, 17253.0 / 339200.0, -22.0 / 525.0, 1.0 / 40.0])


@njit(cache=True)
def _initial_step(y, f0, rtol, atol):
    """First step size (s) from the state ``y`` and its derivative ``f0`` (Hairer & Wanner's
    heuristic, as scipy's select_initial_step)."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f0[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    return 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1


@njit(cache=True)
def integrate(t_out, x0, pp_x, pp_c, p, rtol, atol, max_steps):
    """Adaptive Dormand-Prince 5(4) from t_out[0]; returns (X at every t_out, status, n_rhs).

    Steps are shortened to land exactly on every output time (no interpolation error).
    status 0: success; 1: too many steps; 2: step size underflow; 3: non-finite state.
    """
    n = 2 * NQ
    n_out = t_out.shape[0]
    X = np.full((n_out, n), np.nan)
    s = np.zeros(3 * NCH + 1)
    y = x0.copy()
    X[0] = y
    K = np.empty((7, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    t = t_out[0]
    rhs(t, y, pp_x, pp_c, p, K[0], s)
    n_rhs = 1
    h = _initial_step(y, K[0], rtol, atol)
    if n_out > 1:
        h = min(h, t_out[-1] - t)
    k_out = 1
    steps = 0
    while k_out < n_out:
        t_target = t_out[k_out]
        hit = False
        if t + h >= t_target - 1e-12 * max(1.0, abs(t_target)):
            h = t_target - t
            hit = True
        for st in range(1, 7):
            for i in range(n):
                acc = 0.0
                for j in range(st):
                    acc += _A[st, j] * K[j, i]
                ytmp[i] = y[i] + h * acc
            rhs(t + _C[st] * h, ytmp, pp_x, pp_c, p, K[st], s)
        for i in range(n):
            ynew[i] = ytmp[i]  # stage 7 state is the 5th-order solution (FSAL)
        n_rhs += 6
        err = 0.0
        finite = True
        for i in range(n):
            e = 0.0
            for j in range(7):
                e += _E[j] * K[j, i]
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            err += (h * e / sc) ** 2
            if not math.isfinite(ynew[i]):
                finite = False
        err = math.sqrt(err / n)
        if not finite:
            err = 1e10
        steps += 1
        if steps > max_steps:
            return X, 1, n_rhs
        if err <= 1.0:
            t = t_target if hit else t + h
            for i in range(n):
                y[i] = ynew[i]
                K[0, i] = K[6, i]
            if hit:
                X[k_out] = y
                k_out += 1
            fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            if hit and k_out < n_out:
                # do not let a step shortened to hit an output shrink the next one
                h = max(h * fac, h)
            else:
                h = h * fac
        else:
            if not finite and h < 1e-12:
                return X, 3, n_rhs
            h = h * max(0.2, 0.9 * err ** -0.2)
        if h < 1e-14 * max(1.0, abs(t)):
            return X, 2, n_rhs
    return X, 0, n_rhs


@njit(cache=True)
def evaluate(t_out, X, pp_x, pp_c, p):
    """Outputs at every row of X: OUTPUT_NAMES (markers, energy, tension), then N, tau_f, u'."""
    n_out = t_out.shape[0]
    Y = np.full((n_out, NOUT + 2 + NQ), np.nan)
    s = np.zeros(3 * NCH + 1)
    ud = np.empty(NQ)
    o = np.empty(NOUT)
    for k in range(n_out):
        x = X[k]
        if not math.isfinite(x[0]):
            continue
        eval_inputs(t_out[k], pp_x, pp_c, s)
        N, tau = accelerations(x, s, p, ud)
        outputs(x, s, p, o)
        for i in range(NOUT):
            Y[k, i] = o[i]
        Y[k, NOUT] = N
        Y[k, NOUT + 1] = tau
        for i in range(NQ):
            Y[k, NOUT + 2 + i] = ud[i]
    return Y


# Dense output of Dormand-Prince 5(4): the 4th-order continuous extension scipy's RK45 uses,
# y(t + theta h) = y + h sum_j K_j sum_k P[j, k] theta^(k+1).
_P = np.array([
    [1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0, -12715105075.0 / 11282082432.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0, 87487479700.0 / 32700410799.0],
    [0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0, -10690763975.0 / 1880347072.0],
    [0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0, 701980252875.0 / 199316789632.0],
    [0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0, -1453857185.0 / 822651844.0],
    [0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0, 69997945.0 / 29380423.0],
])


@njit(cache=True)
def integrate_steps(t_out, x0, pp_x, pp_c, p, rtol, atol, max_steps, h_given):
    """Adaptive Dormand-Prince 5(4) from t_out[0] with its own step sizes, the states at t_out from
    its 4th-order dense output; returns (X at every t_out, status, n_rhs, the accepted step sizes).
    Far fewer steps than :func:`integrate` when the outputs are dense (a fit's frames), at the
    interpolant's accuracy (of the order of the tolerances).  A step never crosses the last output
    time.  status 0: success; 1: too many steps; 2: step size underflow; 3: non-finite state.
    With ``h_given`` non-empty it takes exactly those steps instead, without error control (their
    last one is stretched or shortened to land on the last output time).

    Why: adaptive step selection makes the simulated trajectory a slightly rough function of the
    parameters (a step accepted or rejected, sizes that follow the error estimate), at the level of
    the tolerances.  A fit's finite-difference Jacobian and its convergence test see that roughness,
    and where a fit ends then depends on the CPU's rounding.  With the steps frozen (taken from an
    adaptive run at a nearby point), the trajectory is a smooth function of the parameters."""
    n = 2 * NQ
    n_out = t_out.shape[0]
    X = np.full((n_out, n), np.nan)
    s = np.zeros(3 * NCH + 1)
    y = x0.copy()
    X[0] = y
    K = np.empty((7, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    t = t_out[0]
    t_end = t_out[-1]
    frozen = h_given.shape[0] > 0
    hs = np.empty(max(16, h_given.shape[0] if frozen else 256))
    n_h = 0
    rhs(t, y, pp_x, pp_c, p, K[0], s)
    n_rhs = 1
    h = h_given[0] if frozen else _initial_step(y, K[0], rtol, atol)
    h = min(h, t_end - t)
    k_out = 1
    steps = 0
    Q = np.empty((n, 4))
    while k_out < n_out:
        last = False
        if frozen:
            if n_h == h_given.shape[0] - 1 or t + h >= t_end - 1e-12 * max(1.0, abs(t_end)):
                h = t_end - t
                last = True
        elif t + h >= t_end - 1e-12 * max(1.0, abs(t_end)):
            h = t_end - t
            last = True
        for st in range(1, 7):
            for i in range(n):
                acc = 0.0
                for j in range(st):
                    acc += _A[st, j] * K[j, i]
                ytmp[i] = y[i] + h * acc
            rhs(t + _C[st] * h, ytmp, pp_x, pp_c, p, K[st], s)
        for i in range(n):
            ynew[i] = ytmp[i]
        n_rhs += 6
        err = 0.0
        finite = True
        for i in range(n):
            e = 0.0
            for j in range(7):
                e += _E[j] * K[j, i]
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            err += (h * e / sc) ** 2
            if not math.isfinite(ynew[i]):
                finite = False
        err = math.sqrt(err / n)
        if not finite:
            if frozen:
                return X, 3, n_rhs, hs[:n_h]
            err = 1e10
        steps += 1
        if steps > max_steps:
            return X, 1, n_rhs, hs[:n_h]
        if frozen or err <= 1.0:
            t_new = t_end if last else t + h
            # outputs inside (t, t_new]: the continuous extension
            if k_out < n_out and t_out[k_out] <= t_new + 1e-12 * max(1.0, abs(t_new)):
                for i in range(n):
                    for m in range(4):
                        acc = 0.0
                        for j in range(7):
                            acc += K[j, i] * _P[j, m]
                        Q[i, m] = acc
                while k_out < n_out and t_out[k_out] <= t_new + 1e-12 * max(1.0, abs(t_new)):
                    th = (t_out[k_out] - t) / h
                    if k_out == n_out - 1 and last:
                        for i in range(n):
                            X[k_out, i] = ynew[i]
                    else:
                        for i in range(n):
                            v = 0.0
                            pw = th
                            for m in range(4):
                                v += Q[i, m] * pw
                                pw *= th
                            X[k_out, i] = y[i] + h * v
                    k_out += 1
            if n_h == hs.shape[0]:
                grown = np.empty(2 * n_h)
                grown[:n_h] = hs
                hs = grown
            hs[n_h] = h
            n_h += 1
            t = t_new
            for i in range(n):
                y[i] = ynew[i]
                K[0, i] = K[6, i]
            if frozen:
                if n_h < h_given.shape[0]:
                    h = h_given[n_h]
                continue
            fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
            h = h * fac
        else:
            if not finite and h < 1e-12:
                return X, 3, n_rhs, hs[:n_h]
            h = h * max(0.2, 0.9 * err ** -0.2)
        if h < 1e-14 * max(1.0, abs(t)):
            return X, 2, n_rhs, hs[:n_h]
    return X, 0, n_rhs, hs[:n_h]
