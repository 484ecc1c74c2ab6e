/* The time loop of the reduced models (engine = "compiled"), see compiled.py.
 *
 * A line-by-line transcription of the Python coupler for a diagonal heat model (and, with
 * the banded heat of loop_banded.c, appended to this file, for the 1-D FE model):
 * Coupler.evolve / advance / _trial / _stage_solve / _error_norm / _event_function /
 * _locate_event / _switch_mode / _mp_excess / _accept / info (fe_frog/engine/coupler.py), the
 * stages of the schemes be, sdirk2, bdf2 (variable step, with its backward-Euler start),
 * etd1 and etd2 and the step-size Controller (fe_frog/engine/timestepping.py),
 * RigidBody.solve_stage and coupled_pressure (fe_frog/physics/body.py),
 * Friction.value_and_slope and RigidBody.coefficient with the laws Stribeck (43) and
 * Coulomb, regularized (44) or set-valued with its slip branches (fe_frog/physics/friction.py),
 * the resolvent and exponential stages and the error norm of DiagonalThermal
 * (fe_frog/models/base.py), and the formula loads of fe_frog/core/expressions.py as programs
 * (fe_frog/cloop/loadcode.py). Python's max/min are mirrored exactly (PYMAX/PYMIN),
 * and the library is compiled without floating-point contraction, so every operation
 * rounds as in the Python engine; only the order of the dot products over the modes (and
 * of the error norm's matrix products) may differ.
 *
 * Unilateral contact is the coupler's: _contact_function, the located contact loss and
 * closure, _open_stage and _switch_contact (the FE model's open stage on its own
 * operator K + Bi_gap B, as FEThermal.stage_hom_open). What the loop does not take it
 * hands back (status HANDOVER, the state as before the step): a formula that fails to
 * evaluate, a body stage that fails inside an event location (Python raises there), and
 * with prm[PRM_CONTACT_EVENTS] = 0 (the old hand-over, kept as the benchmarks' reference)
 * a contact event.
 *
 * The layouts of the arrays shared with Python (snapshot scalars S_*, prm PRM_*, lp LP_*,
 * ctl CTL_*, cnt CNT_*, res RES_*, the rows OUT_*, SB_*), the status, scheme, body,
 * event, mode and op codes and the tolerances are loop_layout.h, generated at build time
 * from the one table in loop_layout.py (python -m fe_frog.cloop.layout prints it).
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

/* ------------------------------------------------------------ formula programs */
/* CPython's DOUBLE_IS_ODD_INTEGER */
static int odd_integer(double x) { return fmod(fabs(x), 2.0) == 1.0; }

/* CPython's float_pow; *err where it raises (0 ** negative, a complex result, overflow) */
static double py_pow(double iv, double iw, int *err)
{
    int negate = 0;
    double ix;
    if (iw == 0.0) return 1.0;
    if (isnan(iv)) return iv;
    if (isnan(iw)) return iv == 1.0 ? 1.0 : iw;
    if (isinf(iw)) {
        iv = fabs(iv);
        if (iv == 1.0) return 1.0;
        if ((iw > 0.0) == (iv > 1.0)) return fabs(iw);
        return 0.0;
    }
    if (isinf(iv)) {
        int odd = odd_integer(iw);
        if (iw > 0.0) return odd ? iv : fabs(iv);
        return odd ? copysign(0.0, iv) : 0.0;
    }
    if (iv == 0.0) {
        int odd = odd_integer(iw);
        if (iw < 0.0) *err = 1;
        return odd ? iv : 0.0;
    }
    if (iv < 0.0) {
        if (iw != floor(iw)) { *err = 1; return NAN; } /* complex */
        iv = -iv;
        negate = odd_integer(iw);
    }
    if (iv == 1.0) return negate ? -1.0 : 1.0;
    ix = pow(iv, iw);
    if (isinf(ix)) *err = 1; /* _Py_ADJUST_ERANGE1: overflow (an underflow is no error) */
    return negate ? -ix : ix;
}

/* CPython's float_rem */
static double py_mod(double vx, double wx, int *err)
{
    double mod;
    if (wx == 0.0) { *err = 1; return NAN; }
    mod = fmod(vx, wx);
    if (mod) {
        if ((wx < 0) != (mod < 0)) mod += wx;
    } else {
        mod = copysign(0.0, wx);
    }
    return mod;
}

/* CPython's math_1: an error where a NaN comes from a non-NaN or an inf from a finite */
static double math_1(double x, double r, int *err)
{
    if ((isnan(r) && !isnan(x)) || (isinf(r) && isfinite(x))) *err = 1;
    return r;
}

/* Expression.__call__ of the formula whose program starts at code (pairs op, arg). */
static double expr_eval(const double *code, double t, int *err)
{
    double st[EXPR_STACK + 1], v;
    int sp = 0, pc = 0, k, nargs;
    for (;;) {
        int op = (int)code[2 * pc];
        double arg = code[2 * pc + 1];
        double *x = st + sp - 1; /* the top */
        pc += 1;
        switch (op) {
        case OP_END: return st[0];
        case OP_CONST: st[sp++] = arg; break;
        case OP_VAR: st[sp++] = t; break;
        case OP_ADD: x[-1] = x[-1] + x[0]; sp--; break;
        case OP_SUB: x[-1] = x[-1] - x[0]; sp--; break;
        case OP_MUL: x[-1] = x[-1] * x[0]; sp--; break;
        case OP_DIV:
            if (x[0] == 0.0) *err = 1;
            else x[-1] = x[-1] / x[0];
            sp--;
            break;
        case OP_POW: x[-1] = py_pow(x[-1], x[0], err); sp--; break;
        case OP_MOD: x[-1] = py_mod(x[-1], x[0], err); sp--; break;
        case OP_NEG: x[0] = -x[0]; break;
        case OP_POS: break;
        case OP_LT: x[-1] = x[-1] < x[0] ? 1.0 : 0.0; sp--; break;
        case OP_LE: x[-1] = x[-1] <= x[0] ? 1.0 : 0.0; sp--; break;
        case OP_GT: x[-1] = x[-1] > x[0] ? 1.0 : 0.0; sp--; break;
        case OP_GE: x[-1] = x[-1] >= x[0] ? 1.0 : 0.0; sp--; break;
        case OP_JUMP: pc = (int)arg; break;
        case OP_JUMP_IF_FALSE: /* Python's truth of a float: NaN is true */
            sp--;
            if (x[0] == 0.0) pc = (int)arg;
            break;
        case OP_EXP: x[0] = math_1(x[0], exp(x[0]), err); break;
        case OP_LOG: x[0] = math_1(x[0], log(x[0]), err); break;
        case OP_SQRT: x[0] = math_1(x[0], sqrt(x[0]), err); break;
        case OP_SIN: x[0] = math_1(x[0], sin(x[0]), err); break;
        case OP_COS: x[0] = math_1(x[0], cos(x[0]), err); break;
        case OP_TAN: x[0] = math_1(x[0], tan(x[0]), err); break;
        case OP_TANH: x[0] = math_1(x[0], tanh(x[0]), err); break;
        case OP_SINH: x[0] = math_1(x[0], sinh(x[0]), err); break;
        case OP_COSH: x[0] = math_1(x[0], cosh(x[0]), err); break;
        case OP_ABS: x[0] = fabs(x[0]); break;
        case OP_HEAVISIDE: x[0] = x[0] > 0 ? 1.0 : 0.0; break;
        case OP_MIN:
        case OP_MAX: /* the builtins fold left: the first of equal items is kept */
            nargs = (int)arg;
            sp -= nargs;
            v = st[sp];
            for (k = 1; k < nargs; ++k)
                v = op == OP_MIN ? PYMIN(v, st[sp + k]) : PYMAX(v, st[sp + k]);
            st[sp++] = v;
            break;
        default: *err = 1;
        }
        if (*err) return NAN;
    }
}

/* The load (kind, value) of prm at t: a constant, the step, or a formula's program. */
static double load_at(const double *prm, const double *code, int kind, int value, double t,
                      int *err)
{
    if (prm[kind] == LOAD_FORMULA) return expr_eval(code + (size_t)prm[value], t, err);
    return load(prm[kind], prm[value], t);
}

/* ------------------------------------------------------------ friction and body */
/* The law's (f, df/dv) at the speed v >= 0 (Stribeck (43) or Coulomb). */
static void law(double v, const double *lp, double *f, double *df)
{
    if (lp[LP_KIND] == LAW_COULOMB) {
        *f = lp[LP_F0];
        *df = 0.0;
    } else if (v < lp[LP_VMIN]) {
        double e = (lp[LP_F0] - lp[LP_FMIN]) * exp(-lp[LP_B1] * v);
        *f = lp[LP_FMIN] + e;
        *df = -lp[LP_B1] * e;
    } else {
        double d = v - lp[LP_VMIN], den = 1.0 + lp[LP_B2] * d;
        *f = lp[LP_F_VMIN] + lp[LP_B2] * lp[LP_B3] * d * d / den;
        *df = lp[LP_B2] * lp[LP_B3] * d * (2.0 + lp[LP_B2] * d) / (den * den);
    }
}

/* Friction.value_and_slope, regularized (44). */
static void friction(double w, const double *lp, double vstar, double eps0, double *F,
                     double *dF)
{
    double f, df, s, ds, ax;
    law(vstar * fabs(w), lp, &f, &df);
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

/* RigidBody.coefficient(w, branch): 0 the law as given (regularized or set-valued, F(0)
 * = 0), +1/-1 the set-valued slip branch continued through w = 0. */
static void coefficient(double w, int branch, const double *prm, const double *lp, double *F,
                        double *dF)
{
    double f, df, vstar = prm[PRM_VSTAR];
    if (branch == 0 && prm[PRM_FRICTION_MODE] == FRICTION_REGULARIZED) {
        friction(w, lp, vstar, prm[PRM_EPS0], F, dF);
        return;
    }
    law(vstar * fabs(w), lp, &f, &df); /* Friction.magnitude */
    df *= vstar;
    if (branch != 0) {
        *F = branch * f;
        *dF = branch * df * (w >= 0.0 ? 1.0 : -1.0);
    } else if (w > 0.0) {
        *F = f; *dF = df;
    } else if (w < 0.0) {
        *F = -f; *dF = df;
    } else {
        *F = 0.0; *dF = 0.0;
    }
}

/* RigidBody.solve_stage on a branch, implicit coupling. res: w (also on failure), P (c
 * if HEATING_TOO_FAST), g (D then), F, dG, iterations, iterations summed. Returns a
 * BODY_ code. */
static int body_branch(double zd_r, double c, double hF, double P_hom, double P_unit,
                       double guess, int branch, const double *prm, const double *lp,
                       double *res)
{
    double eps1 = prm[PRM_EPS1], m0 = prm[PRM_M0], gam = prm[PRM_GAMMA];
    double ce = c * eps1, drive = ce * m0 * hF;
    double scale = PYMAX(PYMAX(PYMAX(fabs(zd_r), fabs(drive)), fabs(guess)),
                         NEWTON_SCALE_FLOOR);
    double lo = -INFINITY, hi = INFINITY, w = guess, w_ok = 0.0;
    double P = 0.0, F = 0.0, D = 0.0, dG = 0.0;
    int have = 0, broke = 0, it;
    for (it = 1; it < NEWTON_MAX_ITER; ++it) {
        double Fw, dF, Dw, Pw, dP, G, dGw, w_new;
        coefficient(w, branch, prm, lp, &Fw, &dF);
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

/* ------------------------------------------------------------ the coupler's state */
/* The 1-D FE model's banded heat (loop_banded.c, appended to this file): its stage
 * (Heat.solve_stage with the pressure, the wall sum and the unit response), its error
 * filter (FEThermal.error_norm) and its heat integral. */
typedef struct band band_t;
static const double *band_heat(const band_t *B, double c, int keep, const double *r,
                               double q, double *out, double *P_hom, double *wall_hom,
                               double *P_unit, double *wall_unit);
static double band_error_norm(const band_t *B, double c, int keep, const double *e,
                              const double *now, const double *new_, double rtol,
                              double atol, double *out);
static double band_integral(const band_t *B, const double *theta);
static void band_unit_right(const band_t *B, const double *unit, double c, const double *bR,
                            double *uR);
/* The wall model's stage of fe_frog/physics/walls.py (loop_walls.c, appended to this file). */
typedef struct walls walls_t;

/* What Coupler.advance reads and writes (self.*), and the scratch of a trial step. */
typedef struct {
    const band_t *band; /* the FE model's banded heat, NULL for the diagonal models */
    const band_t *band_gap; /* its open-contact heat K + Bi_gap B (Bi_gap != Bi), or NULL */
    walls_t *walls;     /* the wall model (loop_walls.c), NULL for the paper's walls */
    int n, nphi, scheme;
    const double *lam, *beta, *sx, *wx, *phi, *prm, *lp, *code;
    double *xn, *xp, *Sn, *Sp, *mp; /* now.theta, prev.theta, their scalars, the bounds */
    double tau, dtp, dt_next, dt_min; /* dtp: dt_prev, < 0 for None */
    int mode;                         /* MODE_* (MODE_NONE: None) */
    int keep; /* the trial's keep (Coupler.advance's; 0 in event location): FE slots */
    int open;                         /* contact_open */
    double reaction, reaction_now;    /* the last stage's wall reaction, now.reaction */
    int64_t *cnt;
    double *res;
    double Y0s[NS], Y1s[NS];
    double *Y0x, *Y1x, *xr, *unit, *e, *ec; /* stage vectors, r[1], unit, _e, exp cache */
    int K; /* the flux slots at the head of a diagonal model's vector (prm[PRM_SLOTS]) */
    /* walls that differ (prm[PRM_FACES], loop_faces.c): the right face's unit response;
     * of a diagonal model h_K, β_R, β_d and the weights of θ(+1) (code + prm[PRM_FACES_AT]) */
    double *uR;
    const double *hK, *betaR, *betad, *wrx;
} run_t;

static int walls_stage(run_t *R, double *Yx, const double *unit, double c, double t,
                       double hT, double hF, const double *sh, int mode, double P_hom,
                       double wall_hom, double P_unit, double wall_unit, double *Ys);
static void walls_sources(run_t *R, int kind, double a_n, double a);
static void walls_accept(run_t *R);
static int walls_begin(run_t *R, double *ctl);
static int walls_columns(const run_t *R);
static void walls_row(const run_t *R, double *b);
static void walls_end(run_t *R);
static int faces_stage(run_t *R, double *Yx, const double *unit, const double *uR, double c,
                       double t, double hT, double hF, const double *sh, int mode,
                       double P_hom, double wall_hom, double P_unit, double wall_unit,
                       double *Ys);

/* DiagonalThermal._build_exp: the coefficients of the exponential heat step of length h
 * and order 1 or 2 (phi1, phi2 as base.phi1, base.phi2) of the m = n - K modes. ec
 * (5 m): E, A0, A1, and with walls that differ (betaR not NULL) f1 β_R (the right face's
 * response) and f0 β_d (the odd flux's history). */
static void exp_coefficients(double h, int order, int m, const double *lam,
                             const double *beta, const double *betaR, const double *betad,
                             double *ec)
{
    int i;
    for (i = 0; i < m; ++i) {
        double z = -lam[i] * h, p1 = z != 0.0 ? expm1(z) / z : 1.0, p2, f0 = 0.0, f1;
        ec[i] = exp(z);
        if (order == 1) {
            ec[m + i] = 0.0;
            f1 = h * p1;
        } else {
            if (fabs(z) < 1e-2)
                p2 = 0.5 + z * (1.0 / 6 + z * (1.0 / 24 + z * (1.0 / 120 + z / 720)));
            else
                p2 = (expm1(z) - z) / (z * z);
            f0 = h * (p1 - p2);
            ec[m + i] = f0 * beta[i];
            f1 = h * p2;
        }
        ec[2 * m + i] = f1 * beta[i];
        if (betaR) {
            ec[3 * m + i] = f1 * betaR[i];
            ec[4 * m + i] = f0 * betad[i];
        }
    }
}

/* The coefficients of the exponential step (h, order), kept while h and order stay the
 * same (DiagonalThermal's cache): ec[0] h, ec[1] order, then exp_coefficients. */
static const double *exp_cached(const run_t *R, double h, int order)
{
    double *ec = R->ec;
    if (!(ec[0] == h && ec[1] == order)) {
        exp_coefficients(h, order, R->n - R->K, R->lam, R->beta, R->betaR, R->betad, ec + 2);
        ec[0] = h;
        ec[1] = order;
    }
    return ec + 2;
}

/* The end of Coupler._stage_solve, shared by stage() and the FE model's stage_banded():
 * Θ = Θ_hom + g Θ_unit, the wall sum, and the stage scalars (z, ż, the W and Q increments,
 * p, g, F, ...) from the body's w, P, g, F, dG. sh: 0 z_r, 2 dW_r, 3 dQ_r, 5 W, 6 Q. */
static void stage_end(double *Yx, const double *unit, int n, double wall_hom,
                      double wall_unit, const double *sh, double c, double Bi, double hT,
                      double hF, double w, double P, double g, double F, double dG, double *Ys)
{
    double wall;
    int i;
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
}

/* Coupler._stage_solve for one stage in a mode. ex = 0: the resolvent stage, xr the
 * history combination of θ; ex = 1, 2: the exponential heat step of that order from
 * xr = θ_n (DiagonalThermal.stage_exp), with the coefficients ec of exp_coefficients.
 * sh: 0 z_r, 1 zd_r, 2 dW_r, 3 dQ_r, 4 guess (prior.zd), 5 W_now, 6 Q_now. */
static int stage(run_t *R, const double *xr, double c, double t, int ex, const double *ec,
                 const double *sh, int mode, double *Ys, double *Yx)
{
    const double *prm = R->prm, *lam = R->lam, *beta = R->beta, *sx = R->sx, *wx = R->wx;
    double *res = R->res;
    const double *unit = R->unit;
    int err = 0, gap = R->open, exact = 0;
    /* this stage's exchange (the wall model corrects Bi itself) */
    double Bi = prm[PRM_BI], Bi_wall = gap && !R->walls ? prm[PRM_BI_GAP] : Bi;
    double hT = load_at(prm, R->code, PRM_HT_KIND, PRM_HT_VALUE, t, &err);
    double hF = load_at(prm, R->code, PRM_HF_KIND, PRM_HF_VALUE, t, &err);
    double q = Bi_wall * hT, P_hom = 0.0, wall_hom = 0.0, P_unit = 0.0, wall_unit = 0.0;
    double w, P, g, F, dG, wall;
    int i, st, n = R->n, K = R->K, m = n - K;
    if (err) return BODY_LOAD_ERROR;
    if (R->band) { /* the FE model: 1.-3. on its band factors */
        /* a backend with its own Bi_gap operator takes the open stage exactly (1-D FE;
         * its unit response enters with g_gap = 0 below, so that of K + Bi_gap B serves) */
        const band_t *B = gap && R->band_gap && !R->walls ? R->band_gap : R->band;
        exact = B == R->band_gap;
        unit = band_heat(B, c, R->keep, xr, q, Yx, &P_hom, &wall_hom, &P_unit, &wall_unit);
        if (R->walls && prm[PRM_FACES] != 0.0) /* the right face's: (M + c Kt) Θ_R = c b_R */
            band_unit_right(B, unit, c, R->wrx, R->uR);
    } else {
        double *u = R->unit, *uR = R->uR;
        const double *hK = R->hK, *bR = R->betaR;
        /* 1. heat (homogeneous part) and the unit response; the slots after the first
         * (the odd flux d) carry nothing of their own (D_x = 0, unit = 0) */
        u[0] = 1.0;
        Yx[0] = q;
        for (i = 1; i < K; ++i) {
            u[i] = 0.0;
            Yx[i] = 0.0 * xr[i];
            if (ex == 2) Yx[i] += xr[0] * 0.0 + xr[1] * 0.0;
            Yx[i] += q * u[i];
        }
        for (i = K; i < n; ++i) {
            if (ex == 0) {
                double D = 1.0 / (1.0 + c * lam[i - K]);
                u[i] = c * D * beta[i - K];
                Yx[i] = D * xr[i] + q * u[i];
                if (bR) uR[i] = c * D * bR[i - K];
            } else { /* out = E x (+ x[0] A0 (+ x[1] A0_d) for order 2) + q unit, as stage_exp */
                u[i] = ec[2 * m + i - K];
                Yx[i] = ec[i - K] * xr[i];
                if (ex == 2) Yx[i] += xr[0] * ec[m + i - K];
                if (ex == 2 && K == 2) Yx[i] += xr[1] * ec[4 * m + i - K];
                Yx[i] += q * u[i];
                if (bR) uR[i] = ec[3 * m + i - K];
            }
        }
        for (i = 0; bR && i < K; ++i) uR[i] = hK[i];
        /* 2.-3. the pressure and the wall sum, affine in the flux g */
        for (i = 0; i < n; ++i) {
            P_hom += sx[i] * Yx[i];
            wall_hom += wx[i] * Yx[i];
            P_unit += sx[i] * u[i];
            wall_unit += wx[i] * u[i];
        }
    }
    if (R->walls && prm[PRM_FACES] != 0.0) /* walls that differ (fe_frog/engine/faces.py) */
        return faces_stage(R, Yx, unit, R->uR, c, t, hT, hF, sh, mode, P_hom, wall_hom,
                           P_unit, wall_unit, Ys);
    if (R->walls) /* Stages._walls_stage (open too: on the contact operator, with Bi h_T) */
        return walls_stage(R, Yx, unit, c, t, hT, hF, sh, mode, P_hom, wall_hom, P_unit,
                           wall_unit, Ys);
    if (gap) { /* Coupler._open_stage: p = 0, g = 0, Bi_gap at the walls (rank one) */
        double k = exact ? 0.0 : 0.5 * (Bi - prm[PRM_BI_GAP]);
        double g_gap = k != 0.0 ? k * wall_hom / (1.0 - k * wall_unit) : 0.0;
        if (g_gap != 0.0)
            for (i = 0; i < n; ++i) Yx[i] += g_gap * unit[i];
        if (prm[PRM_DRIVE_KIND] >= 0.0) {
            w = load_at(prm, R->code, PRM_DRIVE_KIND, PRM_DRIVE_VALUE, t, &err);
            if (err) return BODY_LOAD_ERROR;
        } else {
            w = sh[1] + c * prm[PRM_EPS1] * prm[PRM_M0] * hF; /* G(w) = w - zd_r - c eps1 m0 hF */
        }
        wall = wall_hom + g_gap * wall_unit;
        Ys[S_ZD] = w;
        Ys[S_Z] = sh[0] + c * w;
        Ys[S_WALL] = wall;
        Ys[S_DW] = sh[2];
        Ys[S_DQ] = sh[3] + c * prm[PRM_BI_GAP] * (2.0 * hT - wall);
        Ys[S_W] = sh[5] + Ys[S_DW];
        Ys[S_WC] = 0.0;
        Ys[S_Q] = sh[6] + Ys[S_DQ];
        Ys[S_QC] = 0.0;
        Ys[S_P] = 0.0; Ys[S_G] = 0.0; Ys[S_F] = 0.0; Ys[S_HF] = hF; Ys[S_DG] = 1.0;
        Ys[S_HT] = hT;
        R->reaction = P_hom + g_gap * P_unit;
        return BODY_OK;
    }
    /* 4. body */
    dG = 1.0;
    if (prm[PRM_DRIVE_KIND] >= 0.0) { /* the velocity drive */
        double dF, Dd, gam = prm[PRM_GAMMA];
        w = load_at(prm, R->code, PRM_DRIVE_KIND, PRM_DRIVE_VALUE, t, &err);
        if (err) return BODY_LOAD_ERROR;
        coefficient(w, 0, prm, R->lp, &F, &dF);
        Dd = 1.0 - gam * F * w * P_unit; /* RigidBody.coupled_pressure */
        if (Dd <= 0.0) {
            res[RES_W] = w;
            res[RES_D] = Dd;
            return BODY_SINGULAR;
        }
        P = P_hom / Dd;
        g = gam * F * w * P;
    } else if (mode == MODE_STICK) {
        w = 0.0; P = P_hom; g = 0.0;
        F = P > 0.0 ? prm[PRM_M0] * hF / P : 0.0;
    } else {
        st = body_branch(sh[1], c, hF, P_hom, P_unit, sh[4], mode == MODE_NONE ? 0 : mode,
                         prm, R->lp, res);
        if (st != BODY_OK) return st;
        w = res[RES_W]; P = res[RES_P]; g = res[RES_G]; F = res[RES_F]; dG = res[RES_DG];
    }
    stage_end(Yx, unit, n, wall_hom, wall_unit, sh, c, Bi, hT, hF, w, P, g, F, dG, Ys);
    R->reaction = P;
    return BODY_OK;
}

/* Coupler._trial: one step of scheme 0 be, 1 sdirk2, 2 bdf2, 3 etd1, 4 etd2
 * (timestepping.SCHEMES) in a mode; the end state in Y1 (sdirk2's first stage in Y0,
 * its stage-2 history combination r[1] in xr). R->dtp: the previous step size (the
 * history of bdf2 and etd2), < 0 for none, which makes the step backward Euler (bdf2) or
 * etd1 (etd2). */
static int trial(run_t *R, int scheme, double dt, int mode)
{
    const double *xn = R->xn, *xp = R->xp, *Sn = R->Sn, *Sp = R->Sp;
    double *Y0x = R->Y0x, *Y1x = R->Y1x, *xr = R->xr, *Y0s = R->Y0s, *Y1s = R->Y1s;
    double sh[7], g, k, c, tau = R->tau, dtp = R->dtp;
    int i, st, n = R->n;
    sh[0] = Sn[S_Z]; sh[1] = Sn[S_ZD]; sh[2] = 0.0; sh[3] = 0.0; sh[4] = Sn[S_ZD];
    sh[5] = Sn[S_W]; sh[6] = Sn[S_Q];
    walls_sources(R, 0, 1.0, 0.0);
    if (scheme == SCHEME_BE || (scheme == SCHEME_BDF2 && dtp < 0.0))
        return stage(R, xn, dt, tau + dt, 0, NULL, sh, mode, Y1s, Y1x);
    if (scheme == SCHEME_ETD1 || (scheme == SCHEME_ETD2 && dtp < 0.0))
        return stage(R, xn, dt, tau + dt, 1, exp_cached(R, dt, 1), sh, mode, Y1s, Y1x);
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
        walls_sources(R, 1, a1, a2);
        if (scheme == SCHEME_ETD2) /* etd2: the heat by the exponential step, the body by BDF2 */
            return stage(R, xn, c, tau + dt, 2, exp_cached(R, dt, 2), sh, mode, Y1s, Y1x);
        for (i = 0; i < n; ++i) xr[i] = a1 * xn[i] + a2 * xp[i];
        return stage(R, xr, c, tau + dt, 0, NULL, sh, mode, Y1s, Y1x);
    }
    g = R->prm[PRM_SDIRK2_GAMMA];
    k = (1.0 - g) / g;
    c = g * dt;
    st = stage(R, xn, c, tau + g * dt, 0, NULL, sh, mode, Y0s, Y0x);
    if (st != BODY_OK) return st;
    for (i = 0; i < n; ++i) xr[i] = (1.0 - k) * xn[i] + k * Y0x[i];
    sh[0] = (1.0 - k) * Sn[S_Z] + k * Y0s[S_Z];
    sh[1] = (1.0 - k) * Sn[S_ZD] + k * Y0s[S_ZD];
    sh[2] = k * Y0s[S_DW];
    sh[3] = k * Y0s[S_DQ];
    sh[4] = Y0s[S_ZD];
    walls_sources(R, 2, 1.0 - k, k);
    return stage(R, xr, c, tau + dt, 0, NULL, sh, mode, Y1s, Y1x);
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

/* Coupler._mp_excess of the trial in Y0/Y1 (two: its stages are sdirk2's). */
static double mp_excess(const run_t *R, int two, double *lo, double *hi)
{
    double tol, wall;
    bounds(R->mp, R->prm[PRM_BI], R->Sn, R->Y0s, R->Y1s, two, lo, hi);
    wall = 0.5 * R->Y1s[S_WALL];
    tol = R->prm[PRM_MP_RTOL] * PYMAX(PYMAX(1.0, fabs(*lo)), isfinite(*hi) ? fabs(*hi) : 0.0);
    return PYMAX(PYMAX(0.0, PYMAX(wall, R->Y1s[S_P]) - *hi - tol), *lo - wall - tol);
}

/* Coupler._error_norm: the embedded SDIRK2 estimate, θ's part by
 * DiagonalThermal.error_norm (filtered by (1 + γ dt λ)⁻¹, evaluated at the points of Φ),
 * or for the FE model FEThermal.error_norm (band_error_norm). */
static double error_norm(run_t *R, double dt)
{
    const double *prm = R->prm, *Sn = R->Sn, *Y0s = R->Y0s, *Y1s = R->Y1s, *phi = R->phi;
    double g = prm[PRM_SDIRK2_GAMMA], d = g - 0.5, k = d / g, c = g * dt, kk;
    double rtol = prm[PRM_RTOL], atol = prm[PRM_ATOL];
    double err_theta = -INFINITY, zd_r1, z_r1, e_zd, e_z, err_zd, err_z;
    int i, j, n = R->n, K = R->K, m = n - K;
    double *e = R->e;
    for (i = 0; i < n; ++i) {
        e[i] = R->Y1x[i] * k;
        e[i] += (-k) * R->xr[i];
        e[i] += (-k) * R->Y0x[i];
        e[i] += k * R->xn[i];
    }
    if (R->band) { /* FEThermal.error_norm: (M + c Kt)^-1 M e, pointwise */
        err_theta = band_error_norm(R->band, c, R->keep, e, R->xn, R->Y1x, rtol, atol,
                                    R->unit);
    } else {
        for (i = K; i < n; ++i) e[i] = 1.0 / (1.0 + c * R->lam[i - K]) * e[i]; /* D e[K:] */
    }
    for (j = 0; j < (R->band ? 0 : R->nphi); ++j) {
        double ef = 0.0, a = 0.0, b = 0.0, sc, r;
        const double *row = phi + (size_t)m * j;
        for (i = 0; i < m; ++i) {
            ef += row[i] * e[i + K];
            a += row[i] * R->xn[i + K];
            b += row[i] * R->Y1x[i + K];
        }
        sc = PYMAX(fabs(a), fabs(b));
        r = fabs(ef) / (atol + rtol * sc);
        err_theta = j == 0 ? r : PYMAX(err_theta, r);
    }
    kk = (1.0 - g) / g; /* stage-2 history weights, see SDIRK2.stages */
    zd_r1 = (1.0 - kk) * Sn[S_ZD] + kk * Y0s[S_ZD];
    z_r1 = (1.0 - kk) * Sn[S_Z] + kk * Y0s[S_Z];
    e_zd = k * ((Y1s[S_ZD] - zd_r1) - (Y0s[S_ZD] - Sn[S_ZD])) / PYMAX(fabs(Y1s[S_DG]), 1.0);
    e_z = k * ((Y1s[S_Z] - z_r1) - (Y0s[S_Z] - Sn[S_Z]));
    err_zd = fabs(e_zd) / (atol + rtol * PYMAX(fabs(Sn[S_ZD]), fabs(Y1s[S_ZD])));
    err_z = fabs(e_z) / (atol + rtol * PYMAX(fabs(Sn[S_Z]), fabs(Y1s[S_Z])));
    return PYMAX(PYMAX(err_theta, err_zd), err_z);
}

/* Controller.level */
static double level(const double *prm, double dt)
{
    double dt_max = prm[PRM_DT_MAX], per = prm[PRM_PER_OCTAVE], k;
    if (dt >= dt_max) return dt_max;
    k = ceil(-per * log2(dt / dt_max) - LEVEL_SLACK);
    return dt_max * pow(2.0, -k / per);
}

/* Controller.propose */
static double propose(const double *prm, double dt, double err)
{
    double fac;
    if (err <= 0.0 || !isfinite(err))
        fac = err <= 0.0 ? prm[PRM_FAC_MAX] : prm[PRM_FAC_MIN];
    else
        fac = PYMIN(prm[PRM_FAC_MAX],
                    PYMAX(prm[PRM_FAC_MIN], prm[PRM_SAFETY] * pow(err, -prm[PRM_EXPONENT])));
    if (err > 1.0) fac = PYMIN(fac, REJECT_FAC_MAX);
    return level(prm, dt * fac);
}

/* Coupler._event_function of the trial's end: > 0 once the mode must change. */
static double event_function(const run_t *R, int mode)
{
    const double *end = R->Y1s;
    if (mode == MODE_STICK) return fabs(R->prm[PRM_M0] * end[S_HF]) - R->lp[LP_F0] * end[S_P];
    return -mode * end[S_ZD];
}

/* Coupler._contact_function of the trial's end: > 0 once the contact must change. */
static double contact_function(const run_t *R)
{
    return R->open ? R->reaction : -R->Y1s[S_P];
}

/* Coupler._locate_event: the Illinois method on the step length in (0, dt], for the
 * stick/slip switch, or (contact) the contact loss or closure. Returns the far end b, or
 * -1 (a load or body stage failed: Python must take the step). */
static double locate_event(run_t *R, double dt, int mode, double phi_dt, int scheme,
                           int contact)
{
    double fa, a = 0.0, b = dt, fb = phi_dt, tol, m, fm;
    int side = 0, it, err = 0, i;
    if (contact) {
        if (R->open) { /* th.pressure(now.theta) */
            fa = 0.0;
            for (i = 0; i < R->n; ++i) fa += R->sx[i] * R->xn[i];
        } else {
            fa = -R->Sn[S_P];
        }
    } else if (mode == MODE_STICK) {
        double hF = load_at(R->prm, R->code, PRM_HF_KIND, PRM_HF_VALUE, R->tau, &err);
        if (err) return -1.0;
        fa = fabs(R->prm[PRM_M0] * hF) - R->lp[LP_F0] * R->Sn[S_P];
    } else {
        fa = -mode * R->Sn[S_ZD];
    }
    fa = PYMIN(fa, -EVENT_PHI_FLOOR); /* φ(0) < 0: the mode was valid at the start */
    tol = EVENT_RTOL * PYMAX(1.0, R->tau) + EVENT_ATOL;
    for (it = 0; it < EVENT_MAX_ITER; ++it) {
        if (b - a <= tol) break;
        m = b - fb * (b - a) / (fb - fa);
        if (!(a < m && m < b) || fb - fa == 0.0) m = 0.5 * (a + b);
        if (trial(R, scheme, m, mode) != BODY_OK) return -1.0;
        fm = contact ? contact_function(R) : event_function(R, mode);
        R->cnt[CNT_EVENT_TRIALS] += 1;
        if (fm > 0.0) {
            b = m; fb = fm;
            if (side == -1) fa *= 0.5;
            side = -1;
        } else {
            a = m; fa = fm;
            if (side == 1) fb *= 0.5;
            side = 1;
        }
        if (fm == 0.0) {
            a = b = m;
            break;
        }
    }
    /* the far end: the new mode is strictly admissible there (no zero-length chatter) */
    return b;
}

/* Coupler._mode_at_rest */
static int mode_at_rest(const run_t *R, const double *snap, double hF)
{
    double m0 = R->prm[PRM_M0];
    if (fabs(m0 * hF) <= R->lp[LP_F0] * snap[S_P]) return MODE_STICK; /* RigidBody.sticks */
    return m0 * hF > 0 ? MODE_SLIP_FWD : MODE_SLIP_BWD;
}

/* Coupler._switch_mode after the located event ev */
static void switch_mode(run_t *R, int ev)
{
    double *now = R->Sn, m0 = R->prm[PRM_M0];
    R->cnt[CNT_EVENTS] += 1;
    if (ev == EVENT_STICK_TO_SLIP) {
        R->cnt[CNT_STICK_TO_SLIP] += 1;
        R->mode = m0 * now[S_HF] > 0 ? MODE_SLIP_FWD : MODE_SLIP_BWD;
    } else {
        now[S_ZD] = 0.0;
        now[S_G] = 0.0;
        R->mode = mode_at_rest(R, now, now[S_HF]);
        if (R->mode == MODE_STICK) {
            R->cnt[CNT_SLIP_TO_STICK] += 1;
            now[S_F] = now[S_P] > 0.0 ? m0 * now[S_HF] / now[S_P] : 0.0; /* _stick_coefficient */
        }
    }
    R->dtp = -1.0; /* a kink: restart multistep history */
}

/* Coupler._switch_contact after the located contact loss or closure ev */
static void switch_contact(run_t *R, int ev)
{
    double *now = R->Sn, dF;
    R->cnt[CNT_EVENTS] += 1;
    now[S_P] = 0.0;
    now[S_G] = 0.0;
    if (ev == EVENT_CONTACT_LOSS) {
        R->cnt[CNT_CONTACT_LOSS] += 1;
        R->open = 1;
        now[S_F] = 0.0;
    } else {
        R->cnt[CNT_CONTACT_CLOSURE] += 1;
        R->open = 0;
        coefficient(now[S_ZD], 0, R->prm, R->lp, &now[S_F], &dF);
        if (R->prm[PRM_SET_VALUED] != 0.0) {
            R->mode = mode_at_rest(R, now, now[S_HF]);
            if (now[S_ZD] != 0.0) R->mode = now[S_ZD] > 0 ? MODE_SLIP_FWD : MODE_SLIP_BWD;
            if (R->mode == MODE_STICK)
                now[S_F] = now[S_P] > 0.0 ? R->prm[PRM_M0] * now[S_HF] / now[S_P] : 0.0;
            else
                coefficient(now[S_ZD], R->mode, R->prm, R->lp, &now[S_F], &dF);
        }
    }
    R->dtp = -1.0; /* a kink: restart multistep history */
}

/* Coupler._accept of the trial in Y0/Y1 (two: its stages are sdirk2's) */
static int accept(run_t *R, int two, double dt)
{
    double lo, hi, *Sn = R->Sn, *Sp = R->Sp, *Y1s = R->Y1s;
    int i, n = R->n, history = R->scheme == SCHEME_BDF2 || R->scheme == SCHEME_ETD2;
    bounds(R->mp, R->prm[PRM_BI], Sn, R->Y0s, Y1s, two, &lo, &hi);
    R->mp[0] = lo;
    R->mp[1] = hi;
    two_sum(Sn[S_W], Sn[S_WC] + Y1s[S_DW], &Y1s[S_W], &Y1s[S_WC]);
    two_sum(Sn[S_Q], Sn[S_QC] + Y1s[S_DQ], &Y1s[S_Q], &Y1s[S_QC]);
    for (i = 0; i < n; ++i) {
        R->xp[i] = R->xn[i];
        R->xn[i] = R->Y1x[i];
    }
    for (i = 0; i < NS; ++i) {
        Sp[i] = Sn[i];
        Sn[i] = Y1s[i];
    }
    if (history) R->dtp = dt;
    walls_accept(R);
    R->reaction_now = R->reaction;
    R->tau += dt;
    R->cnt[CNT_STEPS] += 1;
    return isfinite(Sn[S_Z]) && isfinite(Sn[S_ZD]) && isfinite(Sn[S_P]) && isfinite(Sn[S_WALL]);
}

enum { ACCEPTED, REJECTED, STOPPED, NOT_FINITE, HANDED_OVER };

/* Coupler.advance: try one step of size dt; *taken and *event of an accepted one.
 * STOPPED: a fixed-step body stage failed (res[RES_CODE]); HANDED_OVER: the step is the
 * Python coupler's (a failed load or event trial; a contact event unless
 * prm[PRM_CONTACT_EVENTS]), and what this attempt changed (dt_next, the counters) is
 * undone. */
static int advance(run_t *R, double dt, int keep, double *taken, int *event)
{
    const double *prm = R->prm;
    int mode = R->mode, st, used = R->scheme, ev = EVENT_NONE;
    int adaptive = prm[PRM_ADAPTIVE] != 0.0;
    int modes = prm[PRM_SET_VALUED] != 0.0 && !R->open; /* no stick or slip off the walls */
    int second = R->scheme == SCHEME_SDIRK2 || R->scheme == SCHEME_BDF2 ||
                 R->scheme == SCHEME_ETD2; /* Scheme.order > 1 */
    double err, phi, excess, phi_c = -1.0, lo, hi;
    double dt_next0 = R->dt_next, dtp0 = R->dtp, newton0 = R->res[RES_NEWTON_ITERATIONS];
    int64_t redos0 = R->cnt[CNT_REDOS], trials0 = R->cnt[CNT_EVENT_TRIALS];
    int unilateral = prm[PRM_UNILATERAL] != 0.0;
    R->keep = keep;
    st = trial(R, R->scheme, dt, mode);
    if (st == BODY_LOAD_ERROR) {
        R->res[RES_NEWTON_ITERATIONS] = newton0;
        return HANDED_OVER;
    }
    if (st != BODY_OK) {
        if (!adaptive) {
            R->res[RES_CODE] = st;
            return STOPPED;
        }
        R->cnt[CNT_REJECTED] += 1;
        R->dt_next = level(prm, REJECT_SHRINK * dt);
        return REJECTED;
    }
    err = adaptive ? error_norm(R, dt) : 0.0;
    phi = modes ? event_function(R, mode) : -1.0;
    excess = mp_excess(R, R->scheme == SCHEME_SDIRK2, &lo, &hi);
    if (unilateral) phi_c = contact_function(R);
    if (excess > 0.0 && adaptive) { /* an overshoot is an error like any other */
        err = PYMAX(err, excess / (prm[PRM_ATOL] + prm[PRM_RTOL] *
                                   PYMAX(PYMAX(1.0, fabs(lo)), fabs(hi))));
    } else if (excess > 0.0 && second) { /* overshoot: redo with backward Euler */
        used = SCHEME_BE;
        st = trial(R, SCHEME_BE, dt, mode);
        if (st == BODY_LOAD_ERROR) {
            R->cnt[CNT_REDOS] = redos0;
            R->res[RES_NEWTON_ITERATIONS] = newton0;
            return HANDED_OVER;
        }
        if (st != BODY_OK) {
            R->res[RES_CODE] = st;
            return STOPPED;
        }
        R->cnt[CNT_REDOS] += 1;
        if (modes) phi = event_function(R, mode);
        if (unilateral) phi_c = contact_function(R);
    }
    if (adaptive) {
        double proposal;
        if (err > 1.0) {
            R->cnt[CNT_REJECTED] += 1;
            R->dt_next = propose(prm, dt, err);
            return REJECTED;
        }
        proposal = propose(prm, dt, err);
        /* a step shortened to hit an output time says little about the next one */
        R->dt_next = keep ? proposal : PYMAX(proposal, R->dt_next);
    }
    if (phi_c > 0.0 && prm[PRM_CONTACT_EVENTS] == 0.0) { /* the Python coupler locates it */
        R->dt_next = dt_next0;
        R->cnt[CNT_REDOS] = redos0;
        R->res[RES_NEWTON_ITERATIONS] = newton0;
        return HANDED_OVER;
    }
    if (phi_c > 0.0) { /* contact loss or closure inside the step */
        R->keep = 0; /* the located step's operators are one-off (keep=False) */
        dt = locate_event(R, dt, mode, phi_c, used, 1);
        if (dt < 0.0 || trial(R, used, dt, mode) != BODY_OK) {
            R->dt_next = dt_next0;
            R->cnt[CNT_REDOS] = redos0;
            R->cnt[CNT_EVENT_TRIALS] = trials0;
            R->res[RES_NEWTON_ITERATIONS] = newton0;
            return HANDED_OVER;
        }
        ev = R->open ? EVENT_CONTACT_CLOSURE : EVENT_CONTACT_LOSS;
        /* a stick/slip switch before the contact event comes first */
        if (modes) phi = event_function(R, mode);
    }
    if (modes && phi > 0.0) {
        R->keep = 0;
        dt = locate_event(R, dt, mode, phi, used, 0);
        if (dt < 0.0 || trial(R, used, dt, mode) != BODY_OK) {
            R->dt_next = dt_next0;
            R->cnt[CNT_REDOS] = redos0;
            R->cnt[CNT_EVENT_TRIALS] = trials0;
            R->res[RES_NEWTON_ITERATIONS] = newton0;
            R->dtp = dtp0;
            return HANDED_OVER;
        }
        ev = mode == MODE_STICK ? EVENT_STICK_TO_SLIP : EVENT_SLIP_TO_STOP;
    }
    *taken = dt;
    *event = ev;
    if (!accept(R, used == SCHEME_SDIRK2, dt)) return NOT_FINITE;
    if (ev == EVENT_CONTACT_LOSS || ev == EVENT_CONTACT_CLOSURE) switch_contact(R, ev);
    else if (ev != EVENT_NONE) switch_mode(R, ev);
    return ACCEPTED;
}

/* Coupler.evolve until the next milestone (with CTL_MILESTONE_STOP), the end, a stop, a
 * hand-over or a full buffer, on the state R (fe_frog_run, fe_frog_run_banded). ctl:
 * CTL_* (tau, k_next, dt (dt_next), dt_prev (< 0 for None), mode and contact_open are
 * updated); cnt: CNT_* of this call. out (out_rows x OUT_COLS): the StepInfo rows; sbuf
 * (out_rows x (n + SBUF_COLS)): the state after each row. Returns the status. */
static int run_loop(run_t *R, double *ctl, double *out, int out_rows, double *sbuf)
{
    const double *prm = R->prm, *sx = R->sx;
    double k_next = ctl[CTL_K_NEXT], out_dt = ctl[CTL_OUT_DT], tau_end = ctl[CTL_TAU_END];
    double E0 = ctl[CTL_E0], eps1 = prm[PRM_EPS1], m0 = prm[PRM_M0];
    double runaway_p = prm[PRM_RUNAWAY_P], *xn = R->xn, *mp = R->mp, *res = R->res;
    int64_t *cnt = R->cnt;
    int set_valued = prm[PRM_SET_VALUED] != 0.0;
    int rows = 0, status = DONE, i, n = R->n;
    R->scheme = (int)ctl[CTL_SCHEME];
    R->tau = ctl[CTL_TAU]; R->dtp = ctl[CTL_DT_PREV]; R->dt_next = ctl[CTL_DT];
    R->dt_min = ctl[CTL_DT_MIN]; R->mode = (int)ctl[CTL_MODE];
    R->open = ctl[CTL_CONTACT_OPEN] != 0.0; R->reaction = R->reaction_now = ctl[CTL_REACTION];
    R->keep = 1;
    if (!walls_begin(R, ctl)) return NON_FINITE;
    R->Y0x = malloc((11 * (size_t)n + 2) * sizeof(double));
    if (!R->Y0x) {
        walls_end(R);
        return NON_FINITE;
    }
    R->Y1x = R->Y0x + n; R->xr = R->Y1x + n; R->unit = R->xr + n; R->e = R->unit + n;
    R->ec = R->e + n;
    R->uR = R->ec + 5 * (size_t)n + 2; /* ec: 2 + 5 (n - K) */
    R->K = prm[PRM_SLOTS] >= 1.0 ? (int)prm[PRM_SLOTS] : 1;
    R->hK = R->betaR = R->betad = R->wrx = NULL;
    if (prm[PRM_FACES] != 0.0 && !R->band) {
        const double *at = R->code + (size_t)prm[PRM_FACES_AT];
        int mm = n - R->K;
        R->hK = at; R->betaR = at + 2; R->betad = at + 2 + mm; R->wrx = at + 2 + 2 * mm;
    } else if (prm[PRM_FACES] != 0.0) { /* the FE model: b_R (θ(+1) = b_R · θ) */
        R->wrx = R->code + (size_t)prm[PRM_FACES_AT];
    }
    R->ec[0] = NAN; /* no exponential coefficients yet */
    R->ec[1] = 0.0;
    while (R->tau < tau_end * (1.0 - END_RTOL)) {
        double mark = PYMIN(k_next * out_dt, tau_end), remaining = mark - R->tau;
        double dt = R->dt_next, taken = 0.0, E, W, Q, scale, net, *o, *b, *Snow = R->Sn;
        int keep = 1, a, event = EVENT_NONE, milestone;
        int64_t exchange0 = cnt[CNT_EXCHANGE_ITERATIONS];
        if (dt >= remaining * (1.0 - STEP_RTOL)) {
            dt = remaining;
            keep = fabs(remaining - R->dt_next) <=
                   STEP_RTOL * PYMAX(fabs(remaining), fabs(R->dt_next));
            if (keep) dt = R->dt_next;
        }
        if (dt < R->dt_min) {
            res[RES_DT] = dt;
            status = DT_UNDERFLOW;
            break;
        }
        a = advance(R, dt, keep, &taken, &event);
        if (a == REJECTED) continue;
        if (a == STOPPED) { status = STEP_TOO_LARGE; break; }
        if (a == NOT_FINITE) { status = NON_FINITE; break; }
        if (a == HANDED_OVER) { /* Python takes the step and counts its iterations */
            cnt[CNT_EXCHANGE_ITERATIONS] = exchange0;
            status = HANDOVER;
            break;
        }
        milestone = fabs(R->tau - mark) <= STEP_RTOL * PYMAX(out_dt, 1.0);
        if (milestone) {
            R->tau = mark;
            k_next += 1.0;
        }
        if (R->band) { /* balance_integral: the FE model's heat integral mv . theta */
            E = band_integral(R->band, xn);
        } else { /* the kept modes; sx[0] = R_p weighs the static tail */
            E = 0.0;
            for (i = 1; i < n; ++i) E += sx[i] * xn[i];
            E *= 2.0;
        }
        W = Snow[S_W];
        Q = Snow[S_Q];
        scale = PYMAX(PYMAX(1.0, fabs(W) + fabs(Q)), fabs(E));
        net = (W + Q) + (Snow[S_WC] + Snow[S_QC]);
        o = out + OUT_COLS * (size_t)rows;
        o[OUT_TAU] = R->tau; o[OUT_Z] = Snow[S_Z]; o[OUT_ZDOT] = Snow[S_ZD];
        o[OUT_P] = Snow[S_P]; o[OUT_THETA_WALL] = 0.5 * Snow[S_WALL]; o[OUT_F] = Snow[S_F];
        o[OUT_FRICTION_FORCE] = eps1 * Snow[S_F] * Snow[S_P];
        o[OUT_APPLIED_FORCE] = eps1 * m0 * Snow[S_HF]; o[OUT_DT] = taken;
        o[OUT_ENERGY_RESIDUAL] = ((E - E0) - net) / scale;
        o[OUT_MILESTONE] = milestone ? 1.0 : 0.0; o[OUT_REDOS] = cnt[CNT_REDOS];
        o[OUT_STICK] = set_valued && !R->open && R->mode == MODE_STICK ? 1.0 : 0.0;
        o[OUT_EVENT] = event;
        o[OUT_OPEN] = R->open;
        o[OUT_GAP] = R->open ? -R->reaction_now : 0.0;
        b = sbuf + (size_t)(n + SBUF_COLS + walls_columns(R)) * rows;
        for (i = 0; i < n; ++i) b[i] = xn[i];
        for (i = 0; i < NS; ++i) b[n + i] = Snow[i];
        b[n + SB_MP_LO] = mp[0];
        b[n + SB_MP_HI] = mp[1];
        b[n + SB_MODE] = R->mode;
        b[n + SB_DT_PREV] = R->dtp;
        b[n + SB_DT_NEXT] = R->dt_next;
        b[n + SB_REJECTED] = cnt[CNT_REJECTED];
        b[n + SB_EVENTS] = cnt[CNT_EVENTS];
        b[n + SB_EVENT_TRIALS] = cnt[CNT_EVENT_TRIALS];
        b[n + SB_STICK_TO_SLIP] = cnt[CNT_STICK_TO_SLIP];
        b[n + SB_SLIP_TO_STICK] = cnt[CNT_SLIP_TO_STICK];
        b[n + SB_CONTACT_LOSS] = cnt[CNT_CONTACT_LOSS];
        b[n + SB_CONTACT_CLOSURE] = cnt[CNT_CONTACT_CLOSURE];
        b[n + SB_CONTACT_OPEN] = R->open;
        b[n + SB_REACTION] = R->reaction_now;
        walls_row(R, b + n);
        rows += 1;
        if (Snow[S_P] > runaway_p || fabs(Snow[S_ZD]) > RUNAWAY_ZDOT) {
            status = RUNAWAY;
            break;
        }
        if (milestone && ctl[CTL_MILESTONE_STOP] != 0.0) {
            status = MILESTONE;
            break;
        }
        if (rows == out_rows) {
            status = FULL;
            break;
        }
    }
    free(R->Y0x);
    walls_end(R);
    ctl[CTL_REACTION] = R->reaction_now;
    ctl[CTL_TAU] = R->tau;
    ctl[CTL_K_NEXT] = k_next;
    ctl[CTL_DT_PREV] = R->dtp;
    ctl[CTL_DT] = R->dt_next;
    ctl[CTL_MODE] = R->mode;
    ctl[CTL_CONTACT_OPEN] = R->open;
    cnt[CNT_ROWS] = rows;
    return status;
}

/* Coupler.evolve of a diagonal model (run_loop). phi (nphi x (n - 1)): the points of the
 * error norm; code: the formula programs; the rest as run_loop. */
int fe_frog_run(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                double *mp, int64_t *cnt, const double *lam, const double *beta,
                const double *sx, const double *wx, const double *prm, const double *lp,
                const double *phi, int nphi, const double *code, double *out, int out_rows,
                double *sbuf, double *res)
{
    run_t R;
    R.band = R.band_gap = NULL;
    R.n = n; R.nphi = nphi;
    R.lam = lam; R.beta = beta; R.sx = sx; R.wx = wx; R.phi = phi; R.prm = prm; R.lp = lp;
    R.code = code;
    R.xn = xn; R.xp = xp; R.Sn = Sn; R.Sp = Sp; R.mp = mp;
    R.cnt = cnt; R.res = res;
    return run_loop(&R, ctl, out, out_rows, sbuf);
}

/* One formula program at t (for the tests of loadcode.py): *err as expr_eval's. */
double fe_frog_expr(const double *code, double t, int *err)
{
    *err = 0;
    return expr_eval(code, t, err);
}
