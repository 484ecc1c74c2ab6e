/* Thermal contact beyond the paper on the compiled loop: the wall model's stage.
 *
 * Appended to loop.c (after loop_banded.c) when the loop is built (cloop/build.py). A
 * line-by-line transcription of the Python coupler's wall model: Stages._walls_stage and
 * Stages._exchange_solve (fe_frog/engine/stages.py), Walls.affine, Walls.exchange,
 * ExchangeLaw and the conducting WallLayer (fe_frog/physics/walls.py), with the wall
 * ledger of Coupler._accept. loop.c calls it
 * from five places only: stage() (steps 2.-4. of a stage, after the heat, when
 * prm[PRM_WALLS]), trial() (the stage's history part of the ledger and its prior
 * state), accept() (the ledger's rotation), run_loop() (begin, a row of the state
 * buffer, end).
 *
 * For a frozen exchange coefficient h the extra wall flux of a stage is affine in the
 * frictional flux g, G = a0 + a1 g (walls_affine); the body is solved with P = (P_hom +
 * a0 P_unit) + g (a1 P_unit), and an exchange that depends on the stage's own p (closed)
 * or gap (open) is iterated by the secant method until it repeats to NEWTON_RTOL
 * (walls_stage). The laws are prm[PRM_HC_*] (contact, in p) and prm[PRM_HG_*] (gap, in
 * g): a constant, a table (np.interp: linear, constant outside) or a formula program
 * (loadcode.py), both in code at prm[*_VALUE].
 *
 * The ledger (WL_*: heat by friction, into the walls, through their far sides; totals
 * and increments since the step's start) of now and prev is ctl[CTL_NOW_*] and
 * ctl[CTL_PREV_*], so it goes into every call and comes back out of it; so are the
 * conducting layer's temperatures of now and prev (prm[PRM_LAYER]), after the CTL
 * entries. The layer's stage (C + c K) Θ = C r + c φ e_0, Θ_n = θ_far, is tridiagonal:
 * factorized as LAPACK's dgttrf does (the matrix is diagonally dominant, so without row
 * interchanges; one that would need one is handed to Python) and solved as dgtts2.
 */

#define EXCHANGE_MAX_ITER 61 /* Stages._exchange_solve: range(1, 61) */

/* A conducting wall's layer (one per face with prm[PRM_FACES]); o: the offset of its
 * wall's prm entries (0 the left wall or both, PRM_ETA_R - PRM_ETA the right one) */
typedef struct {
    int nl, o;            /* the layer's cells (nodes 0..nl), 0 for a sink wall */
    double *lnow, *lprev; /* the layers of now and prev (in ctl after CTL_LEN) */
    double *lY[2], *rl, *lu, *dl, *d, *du; /* stage layers, history, unit, factors */
} layer_t;

struct walls { /* walls_t, declared in loop.c */
    double *now, *prev;  /* ctl + CTL_NOW_FRIC, ctl + CTL_PREV_FRIC */
    double Y[2][WL_LEN]; /* the ledgers of the stages in Y0s, Y1s */
    double led[WL_KEYS]; /* the stage's history part of Fric, Win, Far, WinR, FarR */
    double prior_p, prior_reaction; /* the prior stage's p and wall reaction */
    int faces;           /* walls that differ (loop_faces.c): lay[1] is the right wall's */
    layer_t lay[2];
};

/* WallLayer._op's factors of (C + c K) on the nodes 0..nl-1 (LAPACK dgttrf without row
 * interchanges); 0 where dgttrf would interchange rows (then Python takes the step). */
static int layer_factor(const run_t *R, const layer_t *wl, double c)
{
    const double *prm = R->prm + wl->o;
    double k = prm[PRM_LAYER_K], cap = prm[PRM_LAYER_CAP], hx = prm[PRM_LAYER_HX];
    int n = wl->nl, i;
    for (i = 0; i < n; ++i) { /* cap ml[:n] + c k (2/hx), ml = hx (hx/2 at the ends) */
        double ml = i == 0 ? 0.5 * hx : hx;
        wl->d[i] = cap * ml + c * k * (2.0 / hx);
    }
    wl->d[0] = cap * (0.5 * hx) + c * k / hx;
    for (i = 0; i < n - 1; ++i) wl->dl[i] = wl->du[i] = -c * k / hx;
    for (i = 0; i < n - 1; ++i) {
        if (!(fabs(wl->d[i]) >= fabs(wl->dl[i]))) return 0;
        if (wl->d[i] != 0.0) {
            double fact = wl->dl[i] / wl->d[i];
            wl->dl[i] = fact;
            wl->d[i + 1] = wl->d[i + 1] - fact * wl->du[i];
        }
    }
    for (i = 0; i < n; ++i)
        if (wl->d[i] == 0.0) return 0; /* dgttrf's info > 0: Python raises */
    return 1;
}

/* dgtts2 (no transpose, one right-hand side, no interchanges): x <- A^-1 x, n rows */
static void layer_solve(const layer_t *wl, double *x)
{
    int n = wl->nl, i;
    for (i = 0; i < n - 1; ++i) x[i + 1] = x[i + 1] - wl->dl[i] * x[i];
    x[n - 1] = x[n - 1] / wl->d[n - 1];
    if (n > 1) x[n - 2] = (x[n - 2] - wl->du[n - 2] * x[n - 1]) / wl->d[n - 2];
    for (i = n - 3; i >= 0; --i)
        x[i] = (x[i] - wl->du[i] * x[i + 1] - 0.0 * x[i + 2]) / wl->d[i];
}

/* WallLayer.stage_hom and .unit: out = the layer's stage without contact flux (Θ_n =
 * far), lu = its response to a unit contact flux. 0: Python takes the step. */
static int layer_stage(const run_t *R, const layer_t *wl, double c, double far, double *out)
{
    const double *prm = R->prm + wl->o;
    double k = prm[PRM_LAYER_K], cap = prm[PRM_LAYER_CAP], hx = prm[PRM_LAYER_HX];
    int n = wl->nl, i;
    if (!layer_factor(R, wl, c)) return 0;
    for (i = 0; i < n; ++i) out[i] = cap * (i == 0 ? 0.5 * hx : hx) * wl->rl[i];
    out[n - 1] -= -c * k / hx * far; /* rhs[n-1] -= coupling * far */
    layer_solve(wl, out);
    out[n] = far;
    for (i = 0; i <= n; ++i) wl->lu[i] = 0.0;
    wl->lu[0] = c;
    layer_solve(wl, wl->lu);
    return 1;
}

/* WallLayer.far_flux: the flux into the wall through its far side over the stage */
static double layer_far_flux(const run_t *R, const layer_t *wl, double c, const double *theta)
{
    const double *prm = R->prm + wl->o, *r = wl->rl;
    double k = prm[PRM_LAYER_K], cap = prm[PRM_LAYER_CAP], hx = prm[PRM_LAYER_HX];
    int n = wl->nl;
    return cap * (0.5 * hx) * (theta[n] - r[n]) / c + k * (theta[n] - theta[n - 1]) / hx;
}

/* np.interp(x, xs, hs) of a table of n rows (numpy's arr_interp for a scalar x) */
static double walls_interp(double x, const double *xs, const double *hs, int n)
{
    int lo = 0, hi = n - 1, j;
    double slope, r;
    if (x < xs[0]) return hs[0];
    if (x > xs[n - 1]) return hs[n - 1];
    if (x == xs[n - 1]) return hs[n - 1];
    while (hi - lo > 1) { /* xs[lo] <= x < xs[hi] */
        int mid = lo + (hi - lo) / 2;
        if (x >= xs[mid]) lo = mid;
        else hi = mid;
    }
    j = lo;
    if (xs[j] == x) return hs[j];
    slope = (hs[j + 1] - hs[j]) / (xs[j + 1] - xs[j]);
    r = slope * (x - xs[j]) + hs[j];
    if (isnan(r)) {
        r = slope * (x - xs[j + 1]) + hs[j + 1];
        if (isnan(r) && hs[j] == hs[j + 1]) r = hs[j];
    }
    return r;
}

/* Walls.exchange: the Biot number of the contact at p = x (open: of the gap of width x),
 * ExchangeLaw.__call__ (x < 0 taken as 0). */
static double walls_exchange(const run_t *R, int o, int open, double x, int *err)
{
    const double *prm = R->prm + o;
    double kind = prm[open ? PRM_HG_KIND : PRM_HC_KIND];
    double value = prm[open ? PRM_HG_VALUE : PRM_HC_VALUE];
    x = PYMAX(x, 0.0);
    if (kind == EXCH_CONSTANT) return value;
    if (kind == EXCH_FORMULA) return expr_eval(R->code + (size_t)value, x, err);
    {
        int rows = (int)prm[open ? PRM_HG_ROWS : PRM_HC_ROWS];
        const double *xs = R->code + (size_t)value;
        return walls_interp(x, xs, xs + rows, rows);
    }
}

/* Walls.affine: G = a0 + a1 g, the plate's wall temperature t0 + t1 g, the flux into
 * each wall f0 + f1 g (coef: a0, a1, t0, t1, f0, f1). kind 0 sink walls, 1 conducting
 * walls behind the exchange h, 2 perfect contact; S, U the layer's surface temperature
 * without and per unit contact flux. */
static void walls_affine(int kind, double h, double Bo, double hT, double A, double B,
                         double S, double U, double eta, double *coef)
{
    double den = 1.0 + (h - Bo) * B;
    if (kind == 2) { /* θ_s = θ_w = T, φ_p + φ = g */
        double t0, t1, f0, f1;
        den = U + B - B * Bo * U;
        t0 = (U * A + B * S - U * B * Bo * hT) / den;
        t1 = U * B / den;
        f0 = (t0 - S) / U;
        f1 = t1 / U;
        coef[0] = -f0 + Bo * (t0 - hT);
        coef[1] = 1.0 - f1 + Bo * t1;
        coef[2] = t0; coef[3] = t1; coef[4] = f0; coef[5] = f1;
        return;
    }
    if (kind == 1) { /* the 2 x 2 system of T and the layer's surface s, in closed form */
        double a11 = 1.0 + B * (h - Bo), a12 = -B * h, a21 = -U * h, a22 = 1.0 + U * h;
        double det = a11 * a22 - a12 * a21;
        double r1_0 = A - B * Bo * hT, r1_1 = B * eta, r2_0 = S, r2_1 = U * (1.0 - eta);
        double t0 = (r1_0 * a22 - a12 * r2_0) / det, t1 = (r1_1 * a22 - a12 * r2_1) / det;
        double s0 = (a11 * r2_0 - a21 * r1_0) / det, s1 = (a11 * r2_1 - a21 * r1_1) / det;
        coef[0] = h * (s0 - t0) + Bo * (t0 - hT);
        coef[1] = eta + h * (s1 - t1) + Bo * t1;
        coef[2] = t0; coef[3] = t1;
        coef[4] = h * (t0 - s0);
        coef[5] = (1.0 - eta) + h * (t1 - s1);
        return;
    }
    double a0 = (h - Bo) * (hT - A) / den, a1 = eta / den;
    double t0 = A + B * a0, t1 = B * a1;
    coef[0] = a0;
    coef[1] = a1;
    coef[2] = t0;
    coef[3] = t1;
    coef[4] = -(a0 + Bo * (hT - t0));
    coef[5] = 1.0 - (a1 - Bo * t1);
}

static int walls_body(run_t *R, double c, double hF, const double *sh, int mode, double w,
                      double Ph, double Pu, double *out, double *pay);

/* The frozen-h stage of _walls_stage (its phase(x)): *out the stage's x (p, or the gap),
 * pay the body's w, P, g, F, dG then coef. w: the open phase's or the drive's velocity. */
static int walls_phase(run_t *R, int open, double x, double c, double hT, double hF,
                       const double *sh, int mode, double w, double P_hom, double P_unit,
                       double A, double B, double S, double U, double *out, double *pay)
{
    const double *prm = R->prm;
    double *coef = pay + 5, Ph, Pu;
    int err = 0, kind = prm[PRM_LAYER] == 0.0 ? 0 : prm[PRM_PERFECT] != 0.0 && !open ? 2 : 1;
    double h = walls_exchange(R, 0, open, x, &err);
    if (err) return BODY_LOAD_ERROR;
    walls_affine(kind, h, prm[PRM_BI], hT, A, B, S, U, open ? 0.0 : prm[PRM_ETA], coef);
    if (open) {
        *out = -(P_hom + coef[0] * P_unit);
        pay[0] = w; pay[1] = 0.0; pay[2] = 0.0; pay[3] = 0.0; pay[4] = 1.0;
        return BODY_OK;
    }
    Ph = P_hom + coef[0] * P_unit;
    Pu = coef[1] * P_unit;
    return walls_body(R, c, hF, sh, mode, w, Ph, Pu, out, pay);
}

/* Stages._contact_phase: the body's stage in contact with p = Ph + g Pu; *out its p,
 * pay its w, P, g, F, dG. */
static int walls_body(run_t *R, double c, double hF, const double *sh, int mode, double w,
                      double Ph, double Pu, double *out, double *pay)
{
    const double *prm = R->prm;
    double F, dF, D, P;
    int st;
    if (prm[PRM_DRIVE_KIND] >= 0.0) { /* RigidBody.coupled_pressure */
        coefficient(w, 0, prm, R->lp, &F, &dF);
        D = 1.0 - prm[PRM_GAMMA] * F * w * Pu;
        if (D <= 0.0) {
            R->res[RES_W] = w;
            R->res[RES_D] = D;
            return BODY_SINGULAR;
        }
        P = Ph / D;
        *out = P;
        pay[0] = w; pay[1] = P; pay[2] = prm[PRM_GAMMA] * F * w * P; pay[3] = F; pay[4] = 1.0;
        return BODY_OK;
    }
    if (mode == MODE_STICK) {
        F = Ph > 0.0 ? prm[PRM_M0] * hF / Ph : 0.0;
        *out = Ph;
        pay[0] = 0.0; pay[1] = Ph; pay[2] = 0.0; pay[3] = F; pay[4] = 1.0;
        return BODY_OK;
    }
    st = body_branch(sh[1], c, hF, Ph, Pu, sh[4], mode == MODE_NONE ? 0 : mode, prm, R->lp,
                     R->res);
    if (st != BODY_OK) return st;
    *out = R->res[RES_P];
    pay[0] = R->res[RES_W]; pay[1] = R->res[RES_P]; pay[2] = R->res[RES_G];
    pay[3] = R->res[RES_F]; pay[4] = R->res[RES_DG];
    return BODY_OK;
}

/* The stage's body velocity where it is known beforehand (Stages._walls_stage, faces_stage):
 * a velocity drive's w(t), or off both walls the free body's; 0 otherwise. */
static int stage_velocity(const run_t *R, int open, double c, double t, double hF,
                          const double *sh, double *w)
{
    const double *prm = R->prm;
    int err = 0;
    *w = 0.0;
    if (prm[PRM_DRIVE_KIND] >= 0.0) {
        *w = load_at(prm, R->code, PRM_DRIVE_KIND, PRM_DRIVE_VALUE, t, &err);
        return err ? BODY_LOAD_ERROR : BODY_OK;
    }
    if (open) *w = sh[1] + c * prm[PRM_EPS1] * prm[PRM_M0] * hF;
    return BODY_OK;
}

/* A stage's phase(x) for the exchange's argument x (p, or the gap): *out the stage's own x. */
typedef int (*phase_at_t)(run_t *R, const void *ctx, double x, double *out);

/* Stages._exchange_solve: from phase(x) = *out, the secant on x_out − x until it repeats
 * to round-off (the same for walls alike and walls that differ). A secant that does not
 * converge returns BODY_LOAD_ERROR: Python takes the step and raises StepTooLarge. */
static int exchange_secant(run_t *R, phase_at_t phase, const void *ctx, double x,
                           double *out)
{
    double x_prev = 0.0, r_prev = 0.0, r, x_new;
    int k, st, have_prev = 0;
    for (k = 1; k < EXCHANGE_MAX_ITER; ++k) {
        r = *out - x;
        if (fabs(r) <= NEWTON_RTOL * PYMAX(1.0, fabs(*out))) {
            R->cnt[CNT_EXCHANGE_ITERATIONS] += k;
            return BODY_OK;
        }
        if (have_prev && r != r_prev) x_new = x - r * (x - x_prev) / (r - r_prev);
        else x_new = *out;
        x_prev = x; r_prev = r; x = x_new;
        have_prev = 1;
        st = phase(R, ctx, x, out);
        if (st != BODY_OK) return st;
    }
    return BODY_LOAD_ERROR;
}

/* walls_phase's arguments but x, for exchange_secant */
typedef struct {
    int open, mode;
    double c, hT, hF, w, P_hom, P_unit, A, B, S, U;
    const double *sh;
    double *pay;
} walls_ctx_t;

static int walls_phase_at(run_t *R, const void *ctx, double x, double *out)
{
    const walls_ctx_t *a = (const walls_ctx_t *)ctx;
    return walls_phase(R, a->open, x, a->c, a->hT, a->hF, a->sh, a->mode, a->w, a->P_hom,
                       a->P_unit, a->A, a->B, a->S, a->U, out, a->pay);
}

/* The stage's scalars in Ys from the body's pay (w, P, g, F, dG) and the stage's wall sum:
 * dW the frictional heat the plate takes, dQ = dQ_sink + dQ_wall the heat exchanged (the
 * two terms added in this order, as Python does). */
static void stage_scalars(double *Ys, const double *sh, const double *pay, double c,
                          double hF, double hT, double wall, double dW, double dQ_sink,
                          double dQ_wall)
{
    Ys[S_ZD] = pay[0];
    Ys[S_Z] = sh[0] + c * pay[0];
    Ys[S_WALL] = wall;
    Ys[S_DW] = sh[2] + dW;
    Ys[S_DQ] = sh[3] + dQ_sink + dQ_wall;
    Ys[S_W] = sh[5] + Ys[S_DW];
    Ys[S_WC] = 0.0;
    Ys[S_Q] = sh[6] + Ys[S_DQ];
    Ys[S_QC] = 0.0;
    Ys[S_P] = pay[1]; Ys[S_G] = pay[2]; Ys[S_F] = pay[3]; Ys[S_HF] = hF; Ys[S_DG] = pay[4];
    Ys[S_HT] = hT;
}

/* Steps 2.-4. of Coupler._stage_solve with the wall model (Stages._walls_stage and
 * _exchange_solve; a conducting layer's own stage first). The heat stage in Yx (with Bi h_T), its unit response, P_hom,
 * wall_hom, P_unit, wall_unit as stage() computed them; sh as stage()'s. A secant that
 * does not converge returns BODY_LOAD_ERROR: Python takes the step and raises. */
static int walls_stage(run_t *R, double *Yx, const double *unit, double c, double t,
                       double hT, double hF, const double *sh, int mode, double P_hom,
                       double wall_hom, double P_unit, double wall_unit, double *Ys)
{
    walls_t *wl = R->walls;
    const double *prm = R->prm, *now = wl->now;
    double *Yl = wl->Y[Ys == R->Y0s ? 0 : 1];
    double Bo = prm[PRM_BI], A = 0.5 * wall_hom, B = 0.5 * wall_unit, w = 0.0, x, out;
    double pay[11], G, phi, share, wall, eta = prm[PRM_ETA], S = 0.0, U = 0.0, far = 0.0;
    layer_t *ly = &wl->lay[0];
    double *Ylay = ly->nl ? ly->lY[Ys == R->Y0s ? 0 : 1] : NULL;
    int err = 0, st, i, open = R->open, n = R->n;
    int varies = prm[open ? PRM_HG_KIND : PRM_HC_KIND] != EXCH_CONSTANT;
    if (Ylay) { /* the layer's own stage: its surface temperature affine in its flux */
        double tf = load_at(prm, R->code, PRM_FAR_KIND, PRM_FAR_VALUE, t, &err);
        if (err || !layer_stage(R, ly, c, tf, Ylay)) return BODY_LOAD_ERROR;
        S = Ylay[0];
        U = ly->lu[0];
    }
    if ((st = stage_velocity(R, open, c, t, hF, sh, &w)) != BODY_OK) return st;
    x = open ? PYMAX(-wl->prior_reaction, 0.0) : PYMAX(wl->prior_p, 0.0);
    {
        walls_ctx_t a = {open, mode, c, hT, hF, w, P_hom, P_unit, A, B, S, U, sh, pay};
        st = walls_phase_at(R, &a, x, &out);
        if (st != BODY_OK) return st;
        if (varies && (st = exchange_secant(R, walls_phase_at, &a, x, &out)) != BODY_OK)
            return st;
    }
    /* pay: w, P, g, F, dG; pay + 5: a0, a1, t0, t1, f0, f1 */
    G = pay[5] + pay[6] * pay[2];
    for (i = 0; i < n; ++i) Yx[i] += G * unit[i];
    phi = pay[9] + pay[10] * pay[2]; /* the flux into each wall at its contact face */
    if (Ylay) {
        for (i = 0; i <= ly->nl; ++i) Ylay[i] += phi * ly->lu[i];
        far = layer_far_flux(R, ly, c, Ylay);
    }
    share = open ? 0.0 : prm[PRM_PERFECT] != 0.0 ? pay[2] : eta * pay[2];
    wall = wall_hom + G * wall_unit;
    stage_scalars(Ys, sh, pay, c, hF, hT, wall, c * 2.0 * share, c * Bo * (2.0 * hT - wall),
                  c * 2.0 * (G - share));
    R->reaction = open ? P_hom + G * P_unit : pay[1];
    Yl[WL_DFRIC] = wl->led[0] + c * (2.0 * pay[2]);
    Yl[WL_DWIN] = wl->led[1] + c * (2.0 * phi);
    Yl[WL_DFAR] = wl->led[2] + c * (2.0 * far); /* (sink walls: none) */
    Yl[WL_FRIC] = now[WL_FRIC] + Yl[WL_DFRIC];
    Yl[WL_WIN] = now[WL_WIN] + Yl[WL_DWIN];
    Yl[WL_FAR] = now[WL_FAR] + Yl[WL_DFAR];
    return BODY_OK;
}

/* The ledger's part of a stage's sources (_walls_stage's led) and its prior stage, as
 * trial() forms them: kind 0 the step's start only (be, etd1, sdirk2's first stage), 1
 * with a ("n-1") (bdf2, etd2), 2 with a ("s0") (sdirk2's second stage). */
static void walls_sources(run_t *R, int kind, double a_n, double a)
{
    walls_t *wl = R->walls;
    int k, f;
    if (!wl) return;
    for (f = 0; f < 2; ++f) { /* rl = 0 + sum of a X.ext["layer"] (and "layer_R") */
        layer_t *ly = &wl->lay[f];
        for (k = 0; ly->nl && k <= ly->nl; ++k) {
            ly->rl[k] = 0.0 + a_n * ly->lnow[k];
            if (kind == 1) ly->rl[k] += a * ly->lprev[k];
            if (kind == 2) ly->rl[k] += a * ly->lY[0][k];
        }
    }
    for (k = 0; k < WL_KEYS; ++k) {
        if (kind == 1) wl->led[k] = 0.0 + a * (wl->prev[WL_FRIC + k] - wl->now[WL_FRIC + k]);
        else if (kind == 2) wl->led[k] = 0.0 + a * wl->Y[0][WL_DFRIC + k];
        else wl->led[k] = 0.0;
    }
    if (kind == 2) {
        wl->prior_p = R->Y0s[S_P];
        wl->prior_reaction = R->reaction; /* the first stage's */
    } else {
        wl->prior_p = R->Sn[S_P];
        wl->prior_reaction = R->reaction_now;
    }
}

/* Coupler._accept's ledger: end.ext[k] = now.ext[k] + end.ext["d" + k]; prev <- now <- end */
static void walls_accept(run_t *R)
{
    walls_t *wl = R->walls;
    double *end;
    int k, f;
    if (!wl) return;
    end = wl->Y[1];
    for (k = 0; k < WL_KEYS; ++k) end[WL_FRIC + k] = wl->now[WL_FRIC + k] + end[WL_DFRIC + k];
    for (k = 0; k < WL_LEN; ++k) {
        wl->prev[k] = wl->now[k];
        wl->now[k] = end[k];
    }
    for (f = 0; f < 2; ++f) {
        layer_t *ly = &wl->lay[f];
        for (k = 0; ly->nl && k <= ly->nl; ++k) {
            ly->lprev[k] = ly->lnow[k];
            ly->lnow[k] = ly->lY[1][k];
        }
    }
}

/* The cells of a wall's layer (0 for a sink) of prm offset o */
static int walls_cells(const double *prm, int o)
{
    return prm[PRM_LAYER + o] != 0.0 ? (int)prm[PRM_LAYER_CELLS + o] : 0;
}

/* The wall model of a call (NULL for the paper's walls); 0 if it cannot be allocated.
 * ctl after CTL_LEN: the left (or both) layer of now and prev, then the right one's. */
static int walls_begin(run_t *R, double *ctl)
{
    walls_t *wl;
    double *at = ctl + CTL_LEN;
    int f;
    R->walls = NULL;
    if (R->prm[PRM_WALLS] == 0.0) return 1;
    R->walls = calloc(1, sizeof(walls_t));
    if (!R->walls) return 0;
    wl = R->walls;
    wl->now = ctl + CTL_NOW_FRIC;
    wl->prev = ctl + CTL_PREV_FRIC;
    wl->faces = R->prm[PRM_FACES] != 0.0;
    for (f = 0; f < 2; ++f) {
        layer_t *ly = &wl->lay[f];
        ly->o = f ? PRM_ETA_R - PRM_ETA : 0;
        ly->nl = f && !wl->faces ? 0 : walls_cells(R->prm, ly->o);
        ly->lY[0] = NULL;
        if (ly->nl) {
            size_t m = (size_t)ly->nl + 1;
            ly->lnow = at;
            ly->lprev = ly->lnow + m;
            at += 2 * m;
            ly->lY[0] = malloc(7 * m * sizeof(double));
            if (!ly->lY[0]) return 0;
            ly->lY[1] = ly->lY[0] + m; ly->rl = ly->lY[1] + m; ly->lu = ly->rl + m;
            ly->dl = ly->lu + m; ly->d = ly->dl + m; ly->du = ly->d + m;
        }
    }
    return 1;
}

/* The columns a row of the state buffer has after its SBUF entries: the layers of now */
static int walls_columns(const run_t *R)
{
    const double *prm = R->prm;
    int nl = walls_cells(prm, 0), nr = prm[PRM_FACES] != 0.0 ? walls_cells(prm, PRM_ETA_R - PRM_ETA) : 0;
    return (nl ? nl + 1 : 0) + (nr ? nr + 1 : 0);
}

/* The state buffer's wall columns after a row (b: the row's scalars, after its θ) */
static void walls_row(const run_t *R, double *b)
{
    int k, f, at = SBUF_COLS;
    if (!R->walls) return;
    for (k = 0; k < WL_LEN; ++k) b[SB_FRIC + k] = R->walls->now[k];
    b[SB_EXCHANGE_ITERATIONS] = (double)R->cnt[CNT_EXCHANGE_ITERATIONS];
    for (f = 0; f < 2; ++f) {
        const layer_t *ly = &R->walls->lay[f];
        for (k = 0; ly->nl && k <= ly->nl; ++k) b[at++] = ly->lnow[k];
    }
}

static void walls_end(run_t *R)
{
    if (R->walls) {
        free(R->walls->lay[0].lY[0]);
        free(R->walls->lay[1].lY[0]);
    }
    free(R->walls);
    R->walls = NULL;
}
