/* The 1-D FE model on the compiled loop: loop.c's stages over banded operators.
 *
 * Appended to loop.c when the loop is built (models/cloop.py), so it uses loop.c's
 * body(), bounds(), two_sum() and load() unchanged. What differs from the diagonal
 * models is the heat stage only: the FE system of fe_frog/fem/heat.py,
 *
 *     (M + c Kt) Theta = M r + c q b,   Theta_unit = (M + c Kt)^-1 c b,
 *
 * with M, Kt = K + Bi B, b, the pressure weights s (p = s . Theta: the wall reaction of
 * fe_frog/fem/elasticity.py, or eq. (9)) and the heat integral (the lumped mass mv) taken
 * from the matrices and vectors DOLFINx assembled (fe_frog/models/fe/banded.py), in a dof order
 * sorted along x, where they are banded (half bandwidth kb: 1 for P1, 2 for P2).
 * A = c Kt + M is formed entry by entry as Heat._build does (Kt scaled by c, then M
 * added; for lumped mass mv on the diagonal) and factorized once per distinct c, by
 * an LU without pivoting (A is symmetric positive definite), kept in a small cache
 * whose storage Python owns, so it lives across calls.
 *
 * Band storage: row i of a band matrix is band[i w + (j - i + kb)] = A_ij, w = 2 kb + 1,
 * entries outside the matrix zero. vec: the n-vectors mv (lumped mass and heat
 * integral), b (wall load and wall sum), s (pressure), one after the other.
 * A cache slot: the BS_* scalars (c, last use, P_unit, wall_unit), then the factors
 * (n w; the diagonal holds the reciprocal pivots, U's rows are scaled by them), then
 * Theta_unit (n). The cache starts
 * with the BH_* scalars (factorizations made, the use counter).
 *
 * fe_frog_run_banded is fe_frog_run (loop.c) line by line, with trial_banded for trial
 * and the heat integral mv . Theta for balance_integral.
 */

#define BAND_W(kb) (2 * (kb) + 1)
#define SLOT_LEN(n, kb) (BS_LEN + (size_t)(n) * (BAND_W(kb) + 1))

typedef struct {
    int n, kb, lumped, slots;
    const double *Kb, *Mb, *mv, *bv, *sv;
    double *cache;
    int nb;         /* the nonzeros of b (the two wall dofs), for the fused stage */
    const int *ib;
} band_t;

static double dot(const double *a, const double *b, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}

/* out = A x for a band matrix A */
static void band_mult(int n, int kb, const double *A, const double *x, double *out)
{
    int w = BAND_W(kb), i, j;
    for (i = 0; i < n; ++i) {
        int j0 = i - kb > 0 ? i - kb : 0, j1 = i + kb < n - 1 ? i + kb : n - 1;
        double s = 0.0;
        for (j = j0; j <= j1; ++j) s += A[(size_t)i * w + (j - i + kb)] * x[j];
        out[i] = s;
    }
}

/* x <- A^-1 x with the factors of band_factor */
static void band_solve(int n, int kb, const double *LU, double *x)
{
    int w = BAND_W(kb), i, j;
    for (i = 0; i < n; ++i) { /* L y = x, L unit lower */
        int j0 = i - kb > 0 ? i - kb : 0;
        double s = x[i];
        for (j = j0; j < i; ++j) s -= LU[(size_t)i * w + (j - i + kb)] * x[j];
        x[i] = s;
    }
    for (i = n - 1; i >= 0; --i) { /* U x = y, U's rows scaled by their pivots */
        int j1 = i + kb < n - 1 ? i + kb : n - 1;
        double s = x[i] * LU[(size_t)i * w + kb];
        for (j = i + 1; j <= j1; ++j) s -= LU[(size_t)i * w + (j - i + kb)] * x[j];
        x[i] = s;
    }
}

/* LU of A = c Kt + M (Heat._build: Kt.copy(); scale(c); then + M, or + mv on the
 * diagonal for lumped mass), without pivoting. The diagonal keeps 1/pivot and the rest of
 * U's row is scaled by it, so the backward substitution's dependency chain is one
 * multiply-subtract per row. */
static void band_factor(const band_t *B, double c, double *LU)
{
    int n = B->n, kb = B->kb, w = BAND_W(kb), i, j, k;
    size_t len = (size_t)n * w, e;
    for (e = 0; e < len; ++e) LU[e] = c * B->Kb[e];
    if (B->lumped) {
        for (i = 0; i < n; ++i) LU[(size_t)i * w + kb] += B->mv[i];
    } else {
        for (e = 0; e < len; ++e) LU[e] += B->Mb[e];
    }
    for (k = 0; k < n; ++k) {
        int i1 = k + kb < n - 1 ? k + kb : n - 1;
        double piv = LU[(size_t)k * w + kb];
        for (i = k + 1; i <= i1; ++i) {
            double l = LU[(size_t)i * w + (k - i + kb)] / piv;
            LU[(size_t)i * w + (k - i + kb)] = l;
            for (j = k + 1; j <= i1; ++j)
                LU[(size_t)i * w + (j - i + kb)] -= l * LU[(size_t)k * w + (j - k + kb)];
        }
        LU[(size_t)k * w + kb] = 1.0 / piv;
        for (j = k + 1; j <= i1; ++j) LU[(size_t)k * w + (j - k + kb)] /= piv;
    }
}

/* A slot for coefficient c: factors, Theta_unit = A^-1 (c b), P_unit = s . Theta_unit,
 * wall_unit = b . Theta_unit (Heat._build, FEThermal._build_unit). */
static void band_build(const band_t *B, double c, double *slot)
{
    int n = B->n, i;
    double *LU = slot + BS_LEN, *unit = LU + (size_t)n * BAND_W(B->kb);
    band_factor(B, c, LU);
    for (i = 0; i < n; ++i) unit[i] = c * B->bv[i];
    band_solve(n, B->kb, LU, unit);
    slot[BS_C] = c;
    slot[BS_P_UNIT] = dot(B->sv, unit, n);
    slot[BS_WALL_UNIT] = dot(B->bv, unit, n);
}

/* The cached slot of c, built on first use in the least recently used slot (the
 * OperatorCache of heat.py, bounded by the number of slots). */
static double *band_slot(const band_t *B, double c)
{
    double *head = B->cache, *best = NULL;
    size_t len = SLOT_LEN(B->n, B->kb);
    int k;
    for (k = 0; k < B->slots; ++k) {
        double *slot = B->cache + BH_LEN + k * len;
        if (slot[BS_USED] > 0.0 && slot[BS_C] == c) {
            head[BH_TICK] += 1.0;
            slot[BS_USED] = head[BH_TICK];
            return slot;
        }
        if (best == NULL || slot[BS_USED] < best[BS_USED]) best = slot;
    }
    band_build(B, c, best);
    head[BH_BUILDS] += 1.0;
    head[BH_TICK] += 1.0;
    best[BS_USED] = head[BH_TICK];
    return best;
}

/* Heat.solve_stage: out = A^-1 (M r + c q b) */
static void band_stage_hom(const band_t *B, const double *slot, double c, const double *r,
                           double q, double *out)
{
    int n = B->n, i;
    if (B->lumped) {
        for (i = 0; i < n; ++i) out[i] = B->mv[i] * r[i];
    } else {
        band_mult(n, B->kb, B->Mb, r, out);
    }
    if (q != 0.0) {
        double cq = c * q;
        for (i = 0; i < n; ++i) out[i] += cq * B->bv[i];
    }
    band_solve(n, B->kb, slot + BS_LEN, out);
}

/* band_stage_hom fused into two sweeps, with P_hom = s . out and wall_hom = b . out: the
 * right-hand side is formed row by row inside the forward substitution, the dot products
 * accumulate in the backward one (so s . out is summed from the last row to the first),
 * and b, zero but at the walls, enters by its nonzeros only (adding the zero terms would
 * not change a sum). The same values as band_stage_hom and the dot products up to the
 * order of the sum. */
static void band_stage_fused(const band_t *B, const double *slot, double c, const double *r,
                             double q, double *out, double *P_hom, double *wall_hom)
{
    int n = B->n, kb = B->kb, w = BAND_W(kb), i, j, k = 0;
    const double *LU = slot + BS_LEN, *mv = B->mv, *Mb = B->Mb, *sv = B->sv;
    double cq = c * q, P = 0.0, wall = 0.0;
    int wall_next = q != 0.0 && B->nb > 0 ? B->ib[0] : -1; /* ib is ascending */
    for (i = 0; i < n; ++i) { /* rhs_i = (M r)_i (+ c q b_i), then L y = rhs */
        int j0 = i - kb > 0 ? i - kb : 0;
        double rhs, s;
        if (B->lumped) {
            rhs = mv[i] * r[i];
        } else {
            int j1 = i + kb < n - 1 ? i + kb : n - 1;
            rhs = 0.0;
            for (j = j0; j <= j1; ++j) rhs += Mb[(size_t)i * w + (j - i + kb)] * r[j];
        }
        if (i == wall_next) {
            rhs += cq * B->bv[i];
            wall_next = ++k < B->nb ? B->ib[k] : -1;
        }
        s = rhs;
        for (j = j0; j < i; ++j) s -= LU[(size_t)i * w + (j - i + kb)] * out[j];
        out[i] = s;
    }
    for (i = n - 1; i >= 0; --i) { /* U x = y as band_solve, and s . x */
        int j1 = i + kb < n - 1 ? i + kb : n - 1;
        double s = out[i] * LU[(size_t)i * w + kb];
        for (j = i + 1; j <= j1; ++j) s -= LU[(size_t)i * w + (j - i + kb)] * out[j];
        out[i] = s;
        P += sv[i] * s;
    }
    for (k = 0; k < B->nb; ++k) wall += B->bv[B->ib[k]] * out[B->ib[k]];
    *P_hom = P;
    *wall_hom = wall;
}

/* Coupler._stage_solve for one resolvent stage of the FE model (in contact, implicit
 * coupling): as stage() of loop.c with the banded heat. sh as there. */
static int stage_banded(const band_t *B, const double *xr, double c, double t,
                        const double *sh, double *Ys, double *Yx, const double *prm,
                        const double *lp, double *res)
{
    double Bi = prm[PRM_BI], hT = load(prm[PRM_HT_KIND], prm[PRM_HT_VALUE], t);
    double hF = load(prm[PRM_HF_KIND], prm[PRM_HF_VALUE], t);
    double P_hom, wall_hom, P_unit, wall_unit, w, P, g, F, dG;
    const double *slot = band_slot(B, c), *unit;
    int n = B->n, st;
    /* 1. heat (homogeneous part), 2.-3. pressure and wall sum, the unit response */
    band_stage_fused(B, slot, c, xr, Bi * hT, Yx, &P_hom, &wall_hom);
    unit = slot + BS_LEN + (size_t)n * BAND_W(B->kb);
    P_unit = slot[BS_P_UNIT];
    wall_unit = slot[BS_WALL_UNIT];
    /* 4. body */
    st = body(sh[1], c, hF, P_hom, P_unit, sh[4], prm, lp, res);
    if (st != BODY_OK) return st;
    w = res[RES_W]; P = res[RES_P]; g = res[RES_G]; F = res[RES_F]; dG = res[RES_DG];
    stage_end(Yx, unit, n, wall_hom, wall_unit, sh, c, Bi, hT, hF, w, P, g, F, dG, Ys);
    return 0;
}

/* trial() of loop.c for the schemes be, sdirk2, bdf2 on the banded heat. */
static int trial_banded(const band_t *B, int scheme, double dt, double dtp, double tau,
                        const double *xn, const double *xp, const double *Sn,
                        const double *Sp, double *Y0x, double *Y0s, double *Y1x,
                        double *Y1s, double *xr, const double *prm, const double *lp,
                        double *res)
{
    double sh[7], g, k, c;
    int n = B->n, i, st;
    sh[0] = Sn[S_Z]; sh[1] = Sn[S_ZD]; sh[2] = 0.0; sh[3] = 0.0; sh[4] = Sn[S_ZD];
    sh[5] = Sn[S_W]; sh[6] = Sn[S_Q];
    if (scheme == SCHEME_BE || (scheme == SCHEME_BDF2 && dtp < 0.0))
        return stage_banded(B, xn, dt, tau + dt, sh, Y1s, Y1x, prm, lp, res);
    if (scheme == SCHEME_BDF2) {
        volatile double two = 2.0; /* Python's (1 + w) ** 2 is pow(), not a product */
        double w = dt / dtp, den = 1.0 + 2.0 * w;
        double a1 = pow(1.0 + w, two) / den, a2 = -(w * w) / den;
        c = (1.0 + w) / den * dt;
        sh[0] = 0.0 + a1 * Sn[S_Z] + a2 * Sp[S_Z];
        sh[1] = 0.0 + a1 * Sn[S_ZD] + a2 * Sp[S_ZD];
        sh[2] = 0.0 + a2 * ((Sp[S_W] - Sn[S_W]) + (Sp[S_WC] - Sn[S_WC]));
        sh[3] = 0.0 + a2 * ((Sp[S_Q] - Sn[S_Q]) + (Sp[S_QC] - Sn[S_QC]));
        for (i = 0; i < n; ++i) xr[i] = a1 * xn[i] + a2 * xp[i];
        return stage_banded(B, xr, c, tau + dt, sh, Y1s, Y1x, prm, lp, res);
    }
    g = prm[PRM_SDIRK2_GAMMA];
    k = (1.0 - g) / g;
    c = g * dt;
    st = stage_banded(B, xn, c, tau + g * dt, sh, Y0s, Y0x, prm, lp, res);
    if (st != BODY_OK) return st;
    for (i = 0; i < n; ++i) xr[i] = (1.0 - k) * xn[i] + k * Y0x[i];
    sh[0] = (1.0 - k) * Sn[S_Z] + k * Y0s[S_Z];
    sh[1] = (1.0 - k) * Sn[S_ZD] + k * Y0s[S_ZD];
    sh[2] = k * Y0s[S_DW];
    sh[3] = k * Y0s[S_DQ];
    sh[4] = Y0s[S_ZD];
    return stage_banded(B, xr, c, tau + dt, sh, Y1s, Y1x, prm, lp, res);
}

/* The Python path of the same heat (BandedFEThermal.unit and .stage_hom): a slot for c,
 * and Theta_hom with a slot's factors. */
void fe_frog_band_unit(int n, int kb, int lumped, const double *Kb, const double *Mb,
                       const double *vec, double c, double *slot)
{
    band_t B = {n, kb, lumped, 1, Kb, Mb, vec, vec + n, vec + 2 * (size_t)n, NULL, 0, NULL};
    band_build(&B, c, slot);
    slot[BS_USED] = 1.0;
}

void fe_frog_band_stage(int n, int kb, int lumped, const double *Mb, const double *vec,
                        const double *slot, double c, const double *r, double q,
                        double *out)
{
    band_t B = {n, kb, lumped, 1, NULL, Mb, vec, vec + n, vec + 2 * (size_t)n, NULL, 0, NULL};
    band_stage_hom(&B, slot, c, r, q, out);
}

/* fe_frog_run (loop.c) for the banded FE heat: the same arguments but the model's
 * (kb, lumped, Kb, Mb, vec, cache, slots instead of lam, beta, sx, wx). Schemes be,
 * sdirk2, bdf2. */
int fe_frog_run_banded(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                       double *mp, int64_t *cnt, int kb, int lumped, const double *Kb,
                       const double *Mb, const double *vec, double *cache, int slots,
                       const double *prm, const double *lp, double *out, int out_rows,
                       double *sbuf, double *res)
{
    band_t B = {n, kb, lumped, slots, Kb, Mb, vec, vec + n, vec + 2 * (size_t)n, cache, 0,
                NULL};
    double tau = ctl[CTL_TAU], k_next = ctl[CTL_K_NEXT], out_dt = ctl[CTL_OUT_DT];
    double tau_end = ctl[CTL_TAU_END];
    double dt_next = ctl[CTL_DT], dt_min = ctl[CTL_DT_MIN], E0 = ctl[CTL_E0];
    double dtp = ctl[CTL_DT_PREV];
    int scheme = (int)ctl[CTL_SCHEME];
    int second = scheme == SCHEME_SDIRK2 || scheme == SCHEME_BDF2;
    int history = scheme == SCHEME_BDF2;
    double Bi = prm[PRM_BI], eps1 = prm[PRM_EPS1], m0 = prm[PRM_M0];
    double runaway_p = prm[PRM_RUNAWAY_P];
    double Y0s[NS], Y1s[NS];
    double *Y0x = malloc(3 * (size_t)n * sizeof(double));
    double *Y1x = Y0x + n, *xr = Y1x + n;
    int *ib = malloc((size_t)n * sizeof(int));
    int rows = 0, status = DONE, i;
    if (!Y0x || !ib) {
        free(Y0x);
        free(ib);
        return NON_FINITE;
    }
    for (i = 0; i < n; ++i)
        if (B.bv[i] != 0.0) ib[B.nb++] = i;
    B.ib = ib;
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
        st = trial_banded(&B, scheme, dt, dtp, tau, xn, xp, Sn, Sp, Y0x, Y0s, Y1x, Y1s, xr,
                          prm, lp, res);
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
            st = trial_banded(&B, SCHEME_BE, dt, dtp, tau, xn, xp, Sn, Sp, Y0x, Y0s, Y1x,
                              Y1s, xr, prm, lp, res);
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
        /* one sweep: the rotation, the row's copy of theta, and E = mv . theta (the heat
         * integral, Heat.integral, summed in the same order as dot()) */
        b = sbuf + (size_t)(n + SBUF_COLS) * rows;
        E = 0.0;
        for (i = 0; i < n; ++i) {
            double v = Y1x[i];
            xp[i] = xn[i];
            xn[i] = v;
            b[i] = v;
            E += B.mv[i] * v;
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
        for (i = 0; i < NS; ++i) b[n + i] = Sn[i];
        b[n + SB_MP_LO] = mp[0];
        b[n + SB_MP_HI] = mp[1];
        /* what fe_frog_run's rows carry beyond: no modes, events or rejections here */
        o[OUT_STICK] = 0.0;
        o[OUT_EVENT] = EVENT_NONE;
        b[n + SB_MODE] = ctl[CTL_MODE];
        b[n + SB_DT_PREV] = dtp;
        b[n + SB_DT_NEXT] = dt_next;
        b[n + SB_REJECTED] = cnt[CNT_REJECTED];
        b[n + SB_EVENTS] = cnt[CNT_EVENTS];
        b[n + SB_EVENT_TRIALS] = cnt[CNT_EVENT_TRIALS];
        b[n + SB_STICK_TO_SLIP] = cnt[CNT_STICK_TO_SLIP];
        b[n + SB_SLIP_TO_STICK] = cnt[CNT_SLIP_TO_STICK];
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
    free(ib);
    ctl[CTL_TAU] = tau;
    ctl[CTL_K_NEXT] = k_next;
    ctl[CTL_DT_PREV] = dtp;
    ctl[CTL_DT] = dt_next;
    cnt[CNT_ROWS] = rows;
    return status;
}
