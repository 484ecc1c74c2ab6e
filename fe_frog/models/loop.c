/* The time loop of the reduced models (engine = "compiled"), see compiled.py.
 *
 * A line-by-line transcription of the Python coupler for fixed steps of a diagonal heat
 * model: Coupler.evolve / advance / _trial / _stage_solve / _mp_excess / _accept / info
 * (fe_frog/coupler.py), the stages of the schemes be, sdirk2, bdf2 (variable step, with
 * its backward-Euler start), etd1 and etd2 (fe_frog/timestepping.py),
 * RigidBody.solve_stage (fe_frog/body.py), Friction.value_and_slope with the laws
 * Stribeck (43) and Coulomb and the regularization (44) (fe_frog/friction.py), and the
 * resolvent and exponential stages of DiagonalThermal (fe_frog/models/base.py). Python's max/min are mirrored exactly (PYMAX/PYMIN), and the
 * library is compiled without floating-point contraction, so every operation rounds as
 * in the Python engine; only the order of the dot products over the modes may differ.
 *
 * The layouts of the arrays shared with Python (snapshot scalars S_*, prm PRM_*, lp LP_*,
 * ctl CTL_*, cnt CNT_*, res RES_*, the rows OUT_*, SB_*), the status, scheme and body
 * codes and the tolerances are loop_layout.h, generated at build time from the one table
 * in loop_layout.py (python -m fe_frog.models.loop_layout prints it).
 */
#include <math.h>
#include <stdlib.h>

#include "loop_layout.h"

#define PYMAX(a, b) ((b) > (a) ? (b) : (a))
#define PYMIN(a, b) ((b) < (a) ? (b) : (a))

static double load(double kind, double val, double t)
{
    if (kind == LOAD_CONSTANT) return val;
    return t > 0.0 ? 1.0 : 0.0;
}

static void friction(double w, const double *lp, double vstar, double eps0, double *F,
                     double *dF)
{
    double v = vstar * fabs(w), f, df, s, ds, ax;
    if (lp[LP_KIND] == LAW_COULOMB) {
        f = lp[LP_F0];
        df = 0.0;
    } else if (v < lp[LP_VMIN]) {
        double e = (lp[LP_F0] - lp[LP_FMIN]) * exp(-lp[LP_B1] * v);
        f = lp[LP_FMIN] + e;
        df = -lp[LP_B1] * e;
    } else {
        double d = v - lp[LP_VMIN], den = 1.0 + lp[LP_B2] * d;
        f = lp[LP_F_VMIN] + lp[LP_B2] * lp[LP_B3] * d * d / den;
        df = lp[LP_B2] * lp[LP_B3] * d * (2.0 + lp[LP_B2] * d) / (den * den);
    }
    df *= vstar;
    ax = fabs(w);
    if (ax >= eps0) {
        s = w > 0 ? 1.0 : -1.0;
        ds = 0.0;
    } else {
        s = (2.0 - ax / eps0) * w / eps0;
        ds = 2.0 * (1.0 - ax / eps0) / eps0;
    }
    *F = s * f;
    *dF = ds * f + (w >= 0.0 ? s : -s) * df;
}

/* RigidBody.solve_stage, branch 0, implicit coupling. res: 0 w (also on failure), 1 P
 * (c if 3), 2 g (D if 3), 3 F, 4 dG, 5 iterations, 7 iterations summed. Returns 0, or 1 (no convergence), 2 (outside the
 * admissible set), 3 (D < D_MIN: the step is longer than the heating time). */
static int body(double zd_r, double c, double hF, double P_hom, double P_unit, double guess,
                const double *prm, const double *lp, double *res)
{
    double eps1 = prm[PRM_EPS1], m0 = prm[PRM_M0], gam = prm[PRM_GAMMA], vstar = prm[PRM_VSTAR];
    double eps0 = prm[PRM_EPS0];
    double ce = c * eps1, drive = ce * m0 * hF;
    double scale = PYMAX(PYMAX(PYMAX(fabs(zd_r), fabs(drive)), fabs(guess)),
                         NEWTON_SCALE_FLOOR);
    double lo = -INFINITY, hi = INFINITY, w = guess, w_ok = 0.0;
    double P = 0.0, F = 0.0, D = 0.0, dG = 0.0;
    int have = 0, broke = 0, it;
    for (it = 1; it < NEWTON_MAX_ITER; ++it) {
        double Fw, dF, Dw, Pw, dP, G, dGw, w_new;
        friction(w, lp, vstar, eps0, &Fw, &dF);
        Dw = 1.0 - gam * Fw * w * P_unit;
        if (Dw <= 0.0) {
            have = 0;
            if (w > 0.0) hi = PYMIN(hi, w);
            else lo = PYMAX(lo, w);
            w = 0.5 * (w_ok + w);
            continue;
        }
        Pw = P_hom / Dw;
        dP = Pw * gam * P_unit * (dF * w + Fw) / Dw;
        G = w - zd_r - drive + ce * Fw * Pw;
        dGw = 1.0 + ce * (dF * Pw + Fw * dP);
        have = 1;
        P = Pw; F = Fw; D = Dw; dG = dGw;
        w_ok = w;
        if (G == 0.0) { broke = 1; break; }
        if (G < 0.0) lo = PYMAX(lo, w);
        else hi = PYMIN(hi, w);
        w_new = dGw > 0.0 ? w - G / dGw : NAN;
        if (fabs(w_new - w) <= NEWTON_RTOL * PYMAX(fabs(w), NEWTON_SCALE_FRACTION * scale)) {
            broke = 1;
            break;
        }
        if (!(lo < w_new && w_new < hi)) {
            if (isfinite(lo) && isfinite(hi)) {
                w_new = 0.5 * (lo + hi);
                if (w_new == lo || w_new == hi) { broke = 1; break; }
            } else if (isfinite(lo)) {
                w_new = lo + PYMAX(1.0, 2.0 * fabs(lo));
            } else {
                w_new = hi - PYMAX(1.0, 2.0 * fabs(hi));
            }
        }
        w = w_new;
    }
    if (!broke) it = NEWTON_MAX_ITER - 1; /* Python's loop variable after range() ran out */
    res[RES_ITERATIONS] = it;
    res[RES_NEWTON_ITERATIONS] += it;
    res[RES_W] = w;
    if (!broke) return BODY_NOT_CONVERGED;
    if (!have) return BODY_INADMISSIBLE;
    if (D < prm[PRM_D_MIN] && P_hom != 0.0) {
        res[RES_C] = c;
        res[RES_D] = D;
        return BODY_HEATING_TOO_FAST;
    }
    res[RES_W] = w; res[RES_P] = P; res[RES_G] = gam * F * w * P; res[RES_F] = F;
    res[RES_DG] = dG;
    return BODY_OK;
}

/* DiagonalThermal._build_exp: the coefficients of the exponential heat step of length h
 * and order 1 or 2 (phi1, phi2 as base.phi1, base.phi2). ec (3 (n - 1)): E, A0, A1. */
static void exp_coefficients(double h, int order, int n, const double *lam,
                             const double *beta, double *ec)
{
    int m = n - 1, i;
    for (i = 0; i < m; ++i) {
        double z = -lam[i] * h, p1 = z != 0.0 ? expm1(z) / z : 1.0, p2;
        ec[i] = exp(z);
        if (order == 1) {
            ec[m + i] = 0.0;
            ec[2 * m + i] = h * p1 * beta[i];
        } else {
            if (fabs(z) < 1e-2)
                p2 = 0.5 + z * (1.0 / 6 + z * (1.0 / 24 + z * (1.0 / 120 + z / 720)));
            else
                p2 = (expm1(z) - z) / (z * z);
            ec[m + i] = h * (p1 - p2) * beta[i];
            ec[2 * m + i] = h * p2 * beta[i];
        }
    }
}

/* Coupler._stage_solve for one stage. ex = 0: the resolvent stage, xr the history
 * combination of θ; ex = 1, 2: the exponential heat step of that order from xr = θ_n
 * (DiagonalThermal.stage_exp), with the coefficients ec of exp_coefficients.
 * sh: 0 z_r, 1 zd_r, 2 dW_r, 3 dQ_r, 4 guess, 5 W_now, 6 Q_now. */
static int stage(const double *xr, int n, double c, double t, int ex, const double *ec,
                 const double *sh, double *Ys, double *Yx, double *unit, const double *lam,
                 const double *beta, const double *sx, const double *wx, const double *prm,
                 const double *lp, double *res)
{
    double Bi = prm[PRM_BI], hT = load(prm[PRM_HT_KIND], prm[PRM_HT_VALUE], t);
    double hF = load(prm[PRM_HF_KIND], prm[PRM_HF_VALUE], t);
    double q = Bi * hT, P_hom = 0.0, wall_hom = 0.0, P_unit = 0.0, wall_unit = 0.0;
    double w, P, g, F, dG, wall;
    int i, st, m = n - 1;
    unit[0] = 1.0;
    Yx[0] = q;
    for (i = 1; i < n; ++i) {
        if (ex == 0) {
            double D = 1.0 / (1.0 + c * lam[i - 1]);
            unit[i] = c * D * beta[i - 1];
            Yx[i] = D * xr[i] + q * unit[i];
        } else { /* out = E x (+ x[0] A0 for order 2) + q unit, as stage_exp */
            unit[i] = ec[2 * m + i - 1];
            Yx[i] = ec[i - 1] * xr[i];
            if (ex == 2) Yx[i] += xr[0] * ec[m + i - 1];
            Yx[i] += q * unit[i];
        }
    }
    for (i = 0; i < n; ++i) {
        P_hom += sx[i] * Yx[i];
        wall_hom += wx[i] * Yx[i];
        P_unit += sx[i] * unit[i];
        wall_unit += wx[i] * unit[i];
    }
    st = body(sh[1], c, hF, P_hom, P_unit, sh[4], prm, lp, res);
    if (st != BODY_OK) return st;
    w = res[RES_W]; P = res[RES_P]; g = res[RES_G]; F = res[RES_F]; dG = res[RES_DG];
    for (i = 0; i < n; ++i) Yx[i] += g * unit[i];
    wall = wall_hom + g * wall_unit;
    Ys[S_Z] = sh[0] + c * w;
    Ys[S_ZD] = w;
    Ys[S_DW] = sh[2] + c * 2.0 * g;
    Ys[S_DQ] = sh[3] + c * Bi * (2.0 * hT - wall);
    Ys[S_W] = sh[5] + Ys[S_DW];
    Ys[S_WC] = 0.0;
    Ys[S_Q] = sh[6] + Ys[S_DQ];
    Ys[S_QC] = 0.0;
    Ys[S_P] = P; Ys[S_G] = g; Ys[S_F] = F; Ys[S_WALL] = wall; Ys[S_HF] = hF; Ys[S_DG] = dG;
    Ys[S_HT] = hT;
    return 0;
}

/* The coefficients of the exponential step (h, order), kept while h and order stay the
 * same (DiagonalThermal's cache): ec[0] h, ec[1] order, then exp_coefficients. */
static const double *exp_cached(double h, int order, int n, const double *lam,
                                const double *beta, double *ec)
{
    if (!(ec[0] == h && ec[1] == order)) {
        exp_coefficients(h, order, n, lam, beta, ec + 2);
        ec[0] = h;
        ec[1] = order;
    }
    return ec + 2;
}

/* One step of scheme 0 be, 1 sdirk2, 2 bdf2, 3 etd1, 4 etd2 (timestepping.SCHEMES);
 * the end state in Y1. dtp: the previous step size (the history of bdf2 and etd2),
 * < 0 for none, which makes the step backward Euler (bdf2) or etd1 (etd2). */
static int trial(int scheme, double dt, double dtp, double tau, const double *xn,
                 const double *xp, int n, const double *Sn, const double *Sp, double *Y0x,
                 double *Y0s, double *Y1x, double *Y1s, double *xr, double *unit, double *ec,
                 const double *lam, const double *beta, const double *sx, const double *wx,
                 const double *prm, const double *lp, double *res)
{
    double sh[7], g, k, c;
    int i, st;
    sh[0] = Sn[S_Z]; sh[1] = Sn[S_ZD]; sh[2] = 0.0; sh[3] = 0.0; sh[4] = Sn[S_ZD];
    sh[5] = Sn[S_W]; sh[6] = Sn[S_Q];
    if (scheme == SCHEME_BE || (scheme == SCHEME_BDF2 && dtp < 0.0))
        return stage(xn, n, dt, tau + dt, 0, NULL, sh, Y1s, Y1x, unit, lam, beta, sx, wx,
                     prm, lp, res);
    if (scheme == SCHEME_ETD1 || (scheme == SCHEME_ETD2 && dtp < 0.0))
        return stage(xn, n, dt, tau + dt, 1, exp_cached(dt, 1, n, lam, beta, ec), sh, Y1s,
                     Y1x, unit, lam, beta, sx, wx, prm, lp, res);
    if (scheme == SCHEME_BDF2 || scheme == SCHEME_ETD2) {
        /* BDF2.stages: sources ("n", a1), ("n-1", a2), cfac; z_r, zd_r, dW_r, dQ_r summed
         * over the sources as in _stage_solve (W, Q of "n-1" by their increments) */
        volatile double two = 2.0; /* Python's (1 + w) ** 2 is pow(), not a product */
        double w = dt / dtp, den = 1.0 + 2.0 * w;
        double a1 = pow(1.0 + w, two) / den, a2 = -(w * w) / den;
        c = (1.0 + w) / den * dt;
        sh[0] = 0.0 + a1 * Sn[S_Z] + a2 * Sp[S_Z];
        sh[1] = 0.0 + a1 * Sn[S_ZD] + a2 * Sp[S_ZD];
        sh[2] = 0.0 + a2 * ((Sp[S_W] - Sn[S_W]) + (Sp[S_WC] - Sn[S_WC]));
        sh[3] = 0.0 + a2 * ((Sp[S_Q] - Sn[S_Q]) + (Sp[S_QC] - Sn[S_QC]));
        if (scheme == SCHEME_ETD2) /* etd2: the heat by the exponential step, the body by BDF2 */
            return stage(xn, n, c, tau + dt, 2, exp_cached(dt, 2, n, lam, beta, ec), sh,
                         Y1s, Y1x, unit, lam, beta, sx, wx, prm, lp, res);
        for (i = 0; i < n; ++i) xr[i] = a1 * xn[i] + a2 * xp[i];
        return stage(xr, n, c, tau + dt, 0, NULL, sh, Y1s, Y1x, unit, lam, beta, sx, wx,
                     prm, lp, res);
    }
    g = prm[PRM_SDIRK2_GAMMA];
    k = (1.0 - g) / g;
    c = g * dt;
    st = stage(xn, n, c, tau + g * dt, 0, NULL, sh, Y0s, Y0x, unit, lam, beta, sx, wx, prm,
               lp, res);
    if (st != BODY_OK) return st;
    for (i = 0; i < n; ++i) xr[i] = (1.0 - k) * xn[i] + k * Y0x[i];
    sh[0] = (1.0 - k) * Sn[S_Z] + k * Y0s[S_Z];
    sh[1] = (1.0 - k) * Sn[S_ZD] + k * Y0s[S_ZD];
    sh[2] = k * Y0s[S_DW];
    sh[3] = k * Y0s[S_DQ];
    sh[4] = Y0s[S_ZD];
    return stage(xr, n, c, tau + dt, 0, NULL, sh, Y1s, Y1x, unit, lam, beta, sx, wx, prm, lp,
                 res);
}

/* Coupler._mp_bounds over (now, the stages). */
static void bounds(const double *mp, double Bi, const double *Sn, const double *Y0s,
                   const double *Y1s, int two, double *lo, double *hi)
{
    const double *S[3];
    int j, m = 0;
    *lo = mp[0];
    *hi = mp[1];
    S[m++] = Sn;
    if (two) S[m++] = Y0s;
    S[m++] = Y1s;
    for (j = 0; j < m; ++j) {
        *lo = PYMIN(*lo, S[j][S_HT]);
        *hi = Bi > 0.0 ? PYMAX(*hi, S[j][S_HT] + PYMAX(S[j][S_G], 0.0) / Bi) : INFINITY;
    }
}

static void two_sum(double a, double b, double *s, double *e)
{
    double bb;
    *s = a + b;
    bb = *s - a;
    *e = (a - (*s - bb)) + (b - bb);
}

/* Coupler.evolve with fixed steps, until the next milestone, the end, a stop or a full
 * buffer. ctl: 0 tau, 1 k_next, 2 out_dt, 3 tau_end, 4 dt, 5 dt_min, 6 E0, 7 scheme,
 * 8 dt_prev (Coupler.dt_prev, < 0 for None; tau, k_next and dt_prev are updated). cnt: 0 steps, 1 backward-Euler redos, 2 rows written.
 * out (out_rows x 12): the StepInfo rows; sbuf (out_rows x (n + 17)): the state after
 * each row. Returns the status. */
int fe_frog_run(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                double *mp, int64_t *cnt, const double *lam, const double *beta,
                const double *sx, const double *wx, const double *prm, const double *lp,
                double *out, int out_rows, double *sbuf, double *res)
{
    double tau = ctl[CTL_TAU], k_next = ctl[CTL_K_NEXT], out_dt = ctl[CTL_OUT_DT];
    double tau_end = ctl[CTL_TAU_END];
    double dt_next = ctl[CTL_DT], dt_min = ctl[CTL_DT_MIN], E0 = ctl[CTL_E0];
    double dtp = ctl[CTL_DT_PREV];
    int scheme = (int)ctl[CTL_SCHEME];
    /* Scheme.order > 1 (the overshoot redo) and Scheme.uses_history (dt_prev is kept) */
    int second = scheme == SCHEME_SDIRK2 || scheme == SCHEME_BDF2 || scheme == SCHEME_ETD2;
    int history = scheme == SCHEME_BDF2 || scheme == SCHEME_ETD2;
    double Bi = prm[PRM_BI], eps1 = prm[PRM_EPS1], m0 = prm[PRM_M0];
    double runaway_p = prm[PRM_RUNAWAY_P];
    double Y0s[NS], Y1s[NS];
    double *Y0x = malloc((7 * (size_t)n + 2) * sizeof(double));
    double *Y1x = Y0x + n, *xr = Y1x + n, *unit = xr + n, *ec = unit + n;
    int rows = 0, status = DONE, i;
    if (!Y0x) return NON_FINITE;
    ec[0] = NAN; /* no exponential coefficients yet */
    ec[1] = 0.0;
    while (tau < tau_end * (1.0 - END_RTOL)) {
        double mark = PYMIN(k_next * out_dt, tau_end), remaining = mark - tau, dt = dt_next;
        double lo, hi, tol, wall, excess, E, W, Q, scale, net, *o, *b;
        int used = scheme, st, milestone;
        if (dt >= remaining * (1.0 - STEP_RTOL)) {
            dt = remaining;
            if (fabs(remaining - dt_next) <= STEP_RTOL * PYMAX(fabs(remaining), fabs(dt_next)))
                dt = dt_next;
        }
        if (dt < dt_min) {
            res[RES_DT] = dt;
            status = DT_UNDERFLOW;
            break;
        }
        st = trial(scheme, dt, dtp, tau, xn, xp, n, Sn, Sp, Y0x, Y0s, Y1x, Y1s, xr, unit, ec,
                   lam, beta, sx, wx, prm, lp, res);
        if (st != BODY_OK) {
            res[RES_CODE] = st;
            status = STEP_TOO_LARGE;
            break;
        }
        bounds(mp, Bi, Sn, Y0s, Y1s, scheme == SCHEME_SDIRK2, &lo, &hi);
        tol = prm[PRM_MP_RTOL] * PYMAX(PYMAX(1.0, fabs(lo)), isfinite(hi) ? fabs(hi) : 0.0);
        wall = 0.5 * Y1s[S_WALL];
        excess = PYMAX(PYMAX(0.0, PYMAX(wall, Y1s[S_P]) - hi - tol), lo - wall - tol);
        if (excess > 0.0 && second) { /* overshoot: redo with backward Euler */
            used = SCHEME_BE;
            st = trial(SCHEME_BE, dt, dtp, tau, xn, xp, n, Sn, Sp, Y0x, Y0s, Y1x, Y1s, xr, unit,
                       ec, lam, beta, sx, wx, prm, lp, res);
            if (st != BODY_OK) {
                res[RES_CODE] = st;
                status = STEP_TOO_LARGE;
                break;
            }
            cnt[CNT_REDOS] += 1;
        }
        /* accept */
        bounds(mp, Bi, Sn, Y0s, Y1s, used == SCHEME_SDIRK2, &lo, &hi);
        mp[0] = lo;
        mp[1] = hi;
        two_sum(Sn[S_W], Sn[S_WC] + Y1s[S_DW], &Y1s[S_W], &Y1s[S_WC]);
        two_sum(Sn[S_Q], Sn[S_QC] + Y1s[S_DQ], &Y1s[S_Q], &Y1s[S_QC]);
        for (i = 0; i < n; ++i) {
            xp[i] = xn[i];
            xn[i] = Y1x[i];
        }
        for (i = 0; i < NS; ++i) {
            Sp[i] = Sn[i];
            Sn[i] = Y1s[i];
        }
        if (history) dtp = dt;
        tau += dt;
        cnt[CNT_STEPS] += 1;
        if (!(isfinite(Sn[S_Z]) && isfinite(Sn[S_ZD]) && isfinite(Sn[S_P]) &&
              isfinite(Sn[S_WALL]))) {
            status = NON_FINITE;
            break;
        }
        milestone = fabs(tau - mark) <= STEP_RTOL * PYMAX(out_dt, 1.0);
        if (milestone) {
            tau = mark;
            k_next += 1.0;
        }
        E = 0.0; /* balance_integral: the kept modes; sx[0] = R_p weighs the static tail */
        for (i = 1; i < n; ++i) E += sx[i] * xn[i];
        E *= 2.0;
        W = Sn[S_W];
        Q = Sn[S_Q];
        scale = PYMAX(PYMAX(1.0, fabs(W) + fabs(Q)), fabs(E));
        net = (W + Q) + (Sn[S_WC] + Sn[S_QC]);
        o = out + OUT_COLS * (size_t)rows;
        o[OUT_TAU] = tau; o[OUT_Z] = Sn[S_Z]; o[OUT_ZDOT] = Sn[S_ZD]; o[OUT_P] = Sn[S_P];
        o[OUT_THETA_WALL] = 0.5 * Sn[S_WALL]; o[OUT_F] = Sn[S_F];
        o[OUT_FRICTION_FORCE] = eps1 * Sn[S_F] * Sn[S_P];
        o[OUT_APPLIED_FORCE] = eps1 * m0 * Sn[S_HF]; o[OUT_DT] = dt;
        o[OUT_ENERGY_RESIDUAL] = ((E - E0) - net) / scale;
        o[OUT_MILESTONE] = milestone ? 1.0 : 0.0; o[OUT_REDOS] = cnt[CNT_REDOS];
        b = sbuf + (size_t)(n + SBUF_COLS) * rows;
        for (i = 0; i < n; ++i) b[i] = xn[i];
        for (i = 0; i < NS; ++i) b[n + i] = Sn[i];
        b[n + SB_MP_LO] = mp[0];
        b[n + SB_MP_HI] = mp[1];
        rows += 1;
        if (Sn[S_P] > runaway_p || fabs(Sn[S_ZD]) > RUNAWAY_ZDOT) {
            status = RUNAWAY;
            break;
        }
        if (milestone) {
            status = MILESTONE;
            break;
        }
        if (rows == out_rows) {
            status = FULL;
            break;
        }
    }
    free(Y0x);
    ctl[CTL_TAU] = tau;
    ctl[CTL_K_NEXT] = k_next;
    ctl[CTL_DT_PREV] = dtp;
    cnt[CNT_ROWS] = rows;
    return status;
}
