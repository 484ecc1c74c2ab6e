/* The 1-D FE model on the compiled loop: loop.c's stages over banded operators.
 *
 * Appended to loop.c when the loop is built (cloop/build.py). The loop itself is
 * loop.c's (run_loop, advance, trial, the events, the controller, the formula loads);
 * what differs from the diagonal models is the heat only: the FE system of
 * fe_frog/fem/heat.py,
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
 * fe_frog_run_banded runs loop.c's run_loop with this heat: stage() takes steps 1.-3.
 * from band_heat, error_norm() the filtered estimate from band_error_norm
 * (FEThermal.error_norm), and the rows' energy is the heat integral mv . Theta. While
 * the contact is open with Bi_gap != Bi, the stage's heat is that of Kt = K + Bi_gap B
 * (FEThermal.stage_hom_open): a second band_t on those entries, with its own cache.
 */

#define BAND_W(kb) (2 * (kb) + 1)
#define SLOT_LEN(n, kb) (BS_LEN + (size_t)(n) * (BAND_W(kb) + 1))

struct band { /* band_t, declared in loop.c */
    int n, kb, lumped, slots;
    const double *Kb, *Mb, *mv, *bv, *sv;
    double *cache;
    int nb;         /* the nonzeros of b (the two wall dofs), for the fused stage */
    const int *ib;
};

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

/* The cached slot of c, built on first use (linalg.OperatorCache, bounded by the number
 * of slots): with keep, in the least recently used of the kept slots; without (event
 * location, a step shortened to a milestone), in the last slot, the scratch one, so
 * one-off step sizes do not evict the ladder levels. */
static double *band_slot(const band_t *B, double c, int keep)
{
    double *head = B->cache, *best = NULL, *scratch;
    size_t len = SLOT_LEN(B->n, B->kb);
    int k;
    for (k = 0; k < B->slots - 1; ++k) {
        double *slot = B->cache + BH_LEN + k * len;
        if (slot[BS_USED] > 0.0 && slot[BS_C] == c) {
            head[BH_TICK] += 1.0;
            slot[BS_USED] = head[BH_TICK];
            return slot;
        }
        if (best == NULL || slot[BS_USED] < best[BS_USED]) best = slot;
    }
    scratch = B->cache + BH_LEN + (size_t)(B->slots - 1) * len;
    if (!keep) {
        if (scratch[BS_USED] > 0.0 && scratch[BS_C] == c) return scratch;
        best = scratch;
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

/* Steps 1.-3. of Coupler._stage_solve on the banded heat (stage() of loop.c calls it):
 * out = Theta_hom = A^-1 (M r + c q b), P_hom = s . out, wall_hom = b . out, and the unit
 * response of c (returned: the slot's Theta_unit) with its P_unit and wall_unit. */
static const double *band_heat(const band_t *B, double c, int keep, const double *r,
                               double q, double *out, double *P_hom, double *wall_hom,
                               double *P_unit, double *wall_unit)
{
    const double *slot = band_slot(B, c, keep);
    band_stage_fused(B, slot, c, r, q, out, P_hom, wall_hom);
    *P_unit = slot[BS_P_UNIT];
    *wall_unit = slot[BS_WALL_UNIT];
    return slot + BS_LEN + (size_t)B->n * BAND_W(B->kb);
}

/* FEThermal.error_norm: out = (M + c Kt)^-1 M e (Heat.solve_mass_filtered, the stage's
 * factors), then max_i |out_i| / (atol + rtol max(|now_i|, |new_i|)) (PETSc's
 * pointwiseDivide and the infinity norm). */
static double band_error_norm(const band_t *B, double c, int keep, const double *e,
                              const double *now, const double *new_, double rtol,
                              double atol, double *out)
{
    double err = 0.0;
    int i;
    band_stage_hom(B, band_slot(B, c, keep), c, e, 0.0, out);
    for (i = 0; i < B->n; ++i) {
        double sc = PYMAX(fabs(now[i]), fabs(new_[i])) * rtol + atol;
        err = PYMAX(err, fabs(out[i] / sc));
    }
    return err;
}

/* FEThermal.unit_right with the slot whose Theta_unit is unit: uR = A^-1 (c b_R) (one
 * solve per stage, where Python caches it per c with the factors) */
static void band_unit_right(const band_t *B, const double *unit, double c, const double *bR,
                            double *uR)
{
    int n = B->n, i;
    const double *LU = unit - (size_t)n * BAND_W(B->kb);
    for (i = 0; i < n; ++i) uR[i] = 0.0 + c * 1.0 * bR[i];
    band_solve(n, B->kb, LU, uR);
}

/* Heat.integral: the heat integral mv . theta (balance_integral of the FE model) */
static double band_integral(const band_t *B, const double *theta)
{
    return dot(B->mv, theta, B->n);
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

/* Coupler.evolve of the FE model on its banded heat (run_loop of loop.c): the arguments
 * of fe_frog_run but the model's (kb, lumped, Kb, Mb, vec, and the factorization cache
 * with its slots, instead of lam, beta, sx, wx, phi). Schemes be, sdirk2, bdf2. Kb_gap
 * (NULL: none) is K + Bi_gap B, the open contact's operator when Bi_gap != Bi
 * (FEThermal.stage_hom_open), with its own cache cache_gap of as many slots; the contact
 * loss and closure are located in the loop (prm[PRM_CONTACT_EVENTS] = 1) as for the
 * diagonal models. */
int fe_frog_run_banded(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                       double *mp, int64_t *cnt, int kb, int lumped, const double *Kb,
                       const double *Mb, const double *vec, double *cache, int slots,
                       const double *Kb_gap, double *cache_gap, const double *prm,
                       const double *lp, const double *code, double *out, int out_rows,
                       double *sbuf, double *res)
{
    band_t B = {n, kb, lumped, slots, Kb, Mb, vec, vec + n, vec + 2 * (size_t)n, cache, 0,
                NULL};
    band_t G; /* the same but for K + Bi_gap B and its cache */
    int *ib = malloc((size_t)n * sizeof(int)), i, status;
    run_t R;
    if (!ib) return NON_FINITE;
    for (i = 0; i < n; ++i)
        if (B.bv[i] != 0.0) ib[B.nb++] = i;
    B.ib = ib;
    G = B;
    G.Kb = Kb_gap;
    G.cache = cache_gap;
    R.band = &B;
    R.band_gap = Kb_gap ? &G : NULL;
    R.n = n; R.nphi = 0;
    R.lam = R.beta = R.phi = NULL;
    R.sx = B.sv; R.wx = B.bv; R.prm = prm; R.lp = lp; R.code = code;
    R.xn = xn; R.xp = xp; R.Sn = Sn; R.Sp = Sp; R.mp = mp;
    R.cnt = cnt; R.res = res;
    status = run_loop(&R, ctl, out, out_rows, sbuf);
    free(ib);
    return status;
}
