/* The time loop of the reduced models (engine = "compiled"), see compiled.py.
 *
 * A line-by-line transcription of the Python coupler for fixed steps of a diagonal heat
 * model: Coupler.evolve / advance / _stage_solve / _mp_excess / _accept / info
 * (fe_frog/coupler.py), RigidBody.solve_stage (fe_frog/body.py), Friction.value_and_slope
 * with the laws Stribeck (43) and Coulomb and the regularization (44)
 * (fe_frog/friction.py), and the resolvent stage of DiagonalThermal
 * (fe_frog/models/base.py). Python's max/min are mirrored exactly (PYMAX/PYMIN), and the
 * library is compiled without floating-point contraction, so every operation rounds as
 * in the Python engine; only the order of the dot products over the modes may differ.
 *
 * Snapshot scalars, in the order of coupler._SNAPSHOT_SCALARS:
 *   0 z, 1 zd, 2 W, 3 Q, 4 p, 5 g, 6 F, 7 wall, 8 hF, 9 dG, 10 Wc, 11 Qc, 12 dW, 13 dQ, 14 hT
 */
#include <math.h>
#include <stdlib.h>

#define NS 15
#define PYMAX(a, b) ((b) > (a) ? (b) : (a))
#define PYMIN(a, b) ((b) < (a) ? (b) : (a))

enum { DONE = 3, MILESTONE = 1, FULL = 2, STEP_TOO_LARGE = 4, RUNAWAY = 5, NON_FINITE = 6,
       DT_UNDERFLOW = 7 };

/* prm: 0 Bi, 1 gamma, 2 eps1, 3 m0, 4 v*, 5 eps0, 6 runaway_p, 7 MP_RTOL, 8-9 h_T (kind,
 * value), 10-11 h_F, 12 SDIRK2 gamma, 13 D_MIN.
 * lp: 0 kind (0 Stribeck, 1 Coulomb), 1 F0 (or fc), 2 fmin, 3 b1, 4 b2, 5 b3, 6 vmin,
 * 7 f(vmin). */

static double load(double kind, double val, double t)
{
    if (kind == 0.0) return val;
    return t > 0.0 ? 1.0 : 0.0;
}

static void friction(double w, const double *lp, double vstar, double eps0, double *F,
                     double *dF)
{
    double v = vstar * fabs(w), f, df, s, ds, ax;
    if (lp[0] == 1.0) {
        f = lp[1];
        df = 0.0;
    } else if (v < lp[6]) {
        double e = (lp[1] - lp[2]) * exp(-lp[3] * v);
        f = lp[2] + e;
        df = -lp[3] * e;
    } else {
        double d = v - lp[6], den = 1.0 + lp[4] * d;
        f = lp[7] + lp[4] * lp[5] * d * d / den;
        df = lp[4] * lp[5] * d * (2.0 + lp[4] * d) / (den * den);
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
    double eps1 = prm[2], m0 = prm[3], gam = prm[1], vstar = prm[4], eps0 = prm[5];
    double ce = c * eps1, drive = ce * m0 * hF;
    double scale = PYMAX(PYMAX(PYMAX(fabs(zd_r), fabs(drive)), fabs(guess)), 1e-12);
    double lo = -INFINITY, hi = INFINITY, w = guess, w_ok = 0.0;
    double P = 0.0, F = 0.0, D = 0.0, dG = 0.0;
    int have = 0, broke = 0, it;
    for (it = 1; it < 300; ++it) {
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
        if (fabs(w_new - w) <= 1e-14 * PYMAX(fabs(w), 1e-3 * scale)) { broke = 1; break; }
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
    if (!broke) it = 299; /* Python's loop variable after range(1, 300) ran out */
    res[5] = it;
    res[7] += it;
    res[0] = w;
    if (!broke) return 1;
    if (!have) return 2;
    if (D < prm[13] && P_hom != 0.0) {
        res[1] = c;
        res[2] = D;
        return 3;
    }
    res[0] = w; res[1] = P; res[2] = gam * F * w * P; res[3] = F; res[4] = dG;
    return 0;
}

/* Coupler._stage_solve for one resolvent stage. xr: the history combination of θ;
 * sh: 0 z_r, 1 zd_r, 2 dW_r, 3 dQ_r, 4 guess, 5 W_now, 6 Q_now. */
static int stage(const double *xr, int n, double c, double t, const double *sh, double *Ys,
                 double *Yx, double *unit, const double *lam, const double *beta,
                 const double *sx, const double *wx, const double *prm, const double *lp,
                 double *res)
{
    double Bi = prm[0], hT = load(prm[8], prm[9], t), hF = load(prm[10], prm[11], t);
    double q = Bi * hT, P_hom = 0.0, wall_hom = 0.0, P_unit = 0.0, wall_unit = 0.0;
    double w, P, g, F, dG, wall;
    int i, st;
    unit[0] = 1.0;
    Yx[0] = q;
    for (i = 1; i < n; ++i) {
        double D = 1.0 / (1.0 + c * lam[i - 1]);
        unit[i] = c * D * beta[i - 1];
        Yx[i] = D * xr[i] + q * unit[i];
    }
    for (i = 0; i < n; ++i) {
        P_hom += sx[i] * Yx[i];
        wall_hom += wx[i] * Yx[i];
        P_unit += sx[i] * unit[i];
        wall_unit += wx[i] * unit[i];
    }
    st = body(sh[1], c, hF, P_hom, P_unit, sh[4], prm, lp, res);
    if (st != 0) return st;
    w = res[0]; P = res[1]; g = res[2]; F = res[3]; dG = res[4];
    for (i = 0; i < n; ++i) Yx[i] += g * unit[i];
    wall = wall_hom + g * wall_unit;
    Ys[0] = sh[0] + c * w;
    Ys[1] = w;
    Ys[12] = sh[2] + c * 2.0 * g;
    Ys[13] = sh[3] + c * Bi * (2.0 * hT - wall);
    Ys[2] = sh[5] + Ys[12];
    Ys[10] = 0.0;
    Ys[3] = sh[6] + Ys[13];
    Ys[11] = 0.0;
    Ys[4] = P; Ys[5] = g; Ys[6] = F; Ys[7] = wall; Ys[8] = hF; Ys[9] = dG; Ys[14] = hT;
    return 0;
}

/* One step of backward Euler (scheme 0) or SDIRK2 (scheme 1); the end state in Y1. */
static int trial(int scheme, double dt, double tau, const double *xn, int n, const double *Sn,
                 double *Y0x, double *Y0s, double *Y1x, double *Y1s, double *xr, double *unit,
                 const double *lam, const double *beta, const double *sx, const double *wx,
                 const double *prm, const double *lp, double *res)
{
    double sh[7], g, k, c;
    int i, st;
    sh[0] = Sn[0]; sh[1] = Sn[1]; sh[2] = 0.0; sh[3] = 0.0; sh[4] = Sn[1];
    sh[5] = Sn[2]; sh[6] = Sn[3];
    if (scheme == 0)
        return stage(xn, n, dt, tau + dt, sh, Y1s, Y1x, unit, lam, beta, sx, wx, prm, lp,
                     res);
    g = prm[12];
    k = (1.0 - g) / g;
    c = g * dt;
    st = stage(xn, n, c, tau + g * dt, sh, Y0s, Y0x, unit, lam, beta, sx, wx, prm, lp, res);
    if (st != 0) return st;
    for (i = 0; i < n; ++i) xr[i] = (1.0 - k) * xn[i] + k * Y0x[i];
    sh[0] = (1.0 - k) * Sn[0] + k * Y0s[0];
    sh[1] = (1.0 - k) * Sn[1] + k * Y0s[1];
    sh[2] = k * Y0s[12];
    sh[3] = k * Y0s[13];
    sh[4] = Y0s[1];
    return stage(xr, n, c, tau + dt, sh, Y1s, Y1x, unit, lam, beta, sx, wx, prm, lp, res);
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
        *lo = PYMIN(*lo, S[j][14]);
        *hi = Bi > 0.0 ? PYMAX(*hi, S[j][14] + PYMAX(S[j][5], 0.0) / Bi) : INFINITY;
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
 * buffer. ctl: 0 tau, 1 k_next, 2 out_dt, 3 tau_end, 4 dt, 5 dt_min, 6 E0, 7 scheme
 * (tau and k_next are updated). cnt: 0 steps, 1 backward-Euler redos, 2 rows written.
 * out (out_rows x 12): the StepInfo rows; sbuf (out_rows x (n + 17)): the state after
 * each row. Returns the status. */
int fe_frog_run(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                double *mp, long *cnt, const double *lam, const double *beta,
                const double *sx, const double *wx, const double *prm, const double *lp,
                double *out, int out_rows, double *sbuf, double *res)
{
    double tau = ctl[0], k_next = ctl[1], out_dt = ctl[2], tau_end = ctl[3];
    double dt_next = ctl[4], dt_min = ctl[5], E0 = ctl[6];
    int scheme = (int)ctl[7];
    double Bi = prm[0], eps1 = prm[2], m0 = prm[3], runaway_p = prm[6];
    double Y0s[NS], Y1s[NS];
    double *Y0x = malloc(4 * (size_t)n * sizeof(double));
    double *Y1x = Y0x + n, *xr = Y1x + n, *unit = xr + n;
    int rows = 0, status = DONE, i;
    if (!Y0x) return NON_FINITE;
    while (tau < tau_end * (1.0 - 1e-14)) {
        double mark = PYMIN(k_next * out_dt, tau_end), remaining = mark - tau, dt = dt_next;
        double lo, hi, tol, wall, excess, E, W, Q, scale, net, *o, *b;
        int used = scheme, st, milestone;
        if (dt >= remaining * (1.0 - 1e-9)) {
            dt = remaining;
            if (fabs(remaining - dt_next) <= 1e-9 * PYMAX(fabs(remaining), fabs(dt_next)))
                dt = dt_next;
        }
        if (dt < dt_min) {
            res[0] = dt;
            status = DT_UNDERFLOW;
            break;
        }
        st = trial(scheme, dt, tau, xn, n, Sn, Y0x, Y0s, Y1x, Y1s, xr, unit, lam, beta, sx, wx,
                   prm, lp, res);
        if (st != 0) {
            res[6] = st;
            status = STEP_TOO_LARGE;
            break;
        }
        bounds(mp, Bi, Sn, Y0s, Y1s, scheme == 1, &lo, &hi);
        tol = prm[7] * PYMAX(PYMAX(1.0, fabs(lo)), isfinite(hi) ? fabs(hi) : 0.0);
        wall = 0.5 * Y1s[7];
        excess = PYMAX(PYMAX(0.0, PYMAX(wall, Y1s[4]) - hi - tol), lo - wall - tol);
        if (excess > 0.0 && scheme == 1) { /* overshoot: redo with backward Euler */
            used = 0;
            st = trial(0, dt, tau, xn, n, Sn, Y0x, Y0s, Y1x, Y1s, xr, unit, lam, beta, sx, wx,
                       prm, lp, res);
            if (st != 0) {
                res[6] = st;
                status = STEP_TOO_LARGE;
                break;
            }
            cnt[1] += 1;
        }
        /* accept */
        bounds(mp, Bi, Sn, Y0s, Y1s, used == 1, &lo, &hi);
        mp[0] = lo;
        mp[1] = hi;
        two_sum(Sn[2], Sn[10] + Y1s[12], &Y1s[2], &Y1s[10]);
        two_sum(Sn[3], Sn[11] + Y1s[13], &Y1s[3], &Y1s[11]);
        for (i = 0; i < n; ++i) {
            xp[i] = xn[i];
            xn[i] = Y1x[i];
        }
        for (i = 0; i < NS; ++i) {
            Sp[i] = Sn[i];
            Sn[i] = Y1s[i];
        }
        tau += dt;
        cnt[0] += 1;
        if (!(isfinite(Sn[0]) && isfinite(Sn[1]) && isfinite(Sn[4]) && isfinite(Sn[7]))) {
            status = NON_FINITE;
            break;
        }
        milestone = fabs(tau - mark) <= 1e-9 * PYMAX(out_dt, 1.0);
        if (milestone) {
            tau = mark;
            k_next += 1.0;
        }
        E = 0.0;
        for (i = 0; i < n; ++i) E += sx[i] * xn[i];
        E *= 2.0;
        W = Sn[2];
        Q = Sn[3];
        scale = PYMAX(PYMAX(1.0, fabs(W) + fabs(Q)), fabs(E));
        net = (W + Q) + (Sn[10] + Sn[11]);
        o = out + 12 * (size_t)rows;
        o[0] = tau; o[1] = Sn[0]; o[2] = Sn[1]; o[3] = Sn[4]; o[4] = 0.5 * Sn[7];
        o[5] = Sn[6]; o[6] = eps1 * Sn[6] * Sn[4]; o[7] = eps1 * m0 * Sn[8]; o[8] = dt;
        o[9] = ((E - E0) - net) / scale; o[10] = milestone ? 1.0 : 0.0; o[11] = cnt[1];
        b = sbuf + (size_t)(n + 17) * rows;
        for (i = 0; i < n; ++i) b[i] = xn[i];
        for (i = 0; i < NS; ++i) b[n + i] = Sn[i];
        b[n + 15] = mp[0];
        b[n + 16] = mp[1];
        rows += 1;
        if (Sn[4] > runaway_p || fabs(Sn[1]) > 1e12) {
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
    ctl[0] = tau;
    ctl[1] = k_next;
    cnt[2] = rows;
    return status;
}
