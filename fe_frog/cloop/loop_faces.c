/* Walls that differ between the two faces (scene key wall_right) on the compiled loop.
 *
 * Appended after loop_walls.c (cloop/build.py). A line-by-line transcription of
 * fe_frog/engine/faces.py (faces_stage) and Walls.face: each face i = L, R has its own
 * extra flux G_i, Θ = Θ_hom + G_L Θ_L + G_R Θ_R with Θ_R the right face's unit response
 * (stage() forms it: uR) and Θ_L = Θ_unit − Θ_R; for a frozen exchange h_i each wall
 * gives the plate φ_i = α_i + β_i g − κ_i θ_i, and a 2 x 2 system in closed form makes
 * G affine in g. An exchange h(p) or h(gap) of either wall is iterated jointly on the
 * one scalar by the secant of walls_stage. The walls' prm entries are at offset 0 (left)
 * and PRM_ETA_R - PRM_ETA (right); their layers are walls->lay[0], lay[1].
 */

/* θ(+1) of a vector: wrx · x */
static double faces_right(const run_t *R, const double *x)
{
    double s = 0.0;
    int i;
    for (i = 0; i < R->n; ++i) s += R->wrx[i] * x[i];
    return s;
}

static double faces_dot(const double *a, const double *x, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) s += a[i] * x[i];
    return s;
}

/* Walls.face: (α, β, κ) of the wall at prm offset o for the exchange h, its layer's
 * stage S, U (a sink: h_T, 0) */
static void faces_face(const double *prm, int o, int open, double h, double S, double U,
                       double *abk)
{
    double eta = open ? 0.0 : prm[PRM_ETA + o], kap;
    if (prm[PRM_LAYER + o] == 0.0) {
        abk[0] = h * S; abk[1] = eta; abk[2] = h;
        return;
    }
    if (prm[PRM_PERFECT + o] != 0.0 && !open) {
        abk[0] = S / U; abk[1] = 1.0; abk[2] = 1.0 / U;
        return;
    }
    kap = h / (1.0 + U * h);
    abk[0] = kap * S; abk[1] = eta + kap * U * (1.0 - eta); abk[2] = kap;
}

/* The stage's numbers the affine map reads (faces_stage's locals) */
typedef struct {
    double Bo, hT, bLL, bLR, bRL, bRR, AL, AR, SL, UL, SR, UR, P_hom, PuL, PuR;
} faces_t;

/* faces_stage's affine(x): coef = G0L, G0R, G1L, G1R; *Ph, *Pu: p = Ph + g Pu */
static int faces_affine(const run_t *R, const faces_t *f, int open, double x, double *coef,
                        double *Ph, double *Pu)
{
    const double *prm = R->prm;
    int o = PRM_ETA_R - PRM_ETA, err = 0;
    double L[3], Rr[3], dL, dR, m11, m12, m21, m22, det, r0L, r0R;
    double hL = walls_exchange(R, 0, open, x, &err), hR = walls_exchange(R, o, open, x, &err);
    if (err) return BODY_LOAD_ERROR;
    faces_face(prm, 0, open, hL, f->SL, f->UL, L);
    faces_face(prm, o, open, hR, f->SR, f->UR, Rr);
    dL = f->Bo - L[2];
    dR = f->Bo - Rr[2];
    m11 = 1.0 - dL * f->bLL; m12 = -dL * f->bLR;
    m21 = -dR * f->bRL; m22 = 1.0 - dR * f->bRR;
    det = m11 * m22 - m12 * m21;
    r0L = L[0] - f->Bo * f->hT + dL * f->AL;
    r0R = Rr[0] - f->Bo * f->hT + dR * f->AR;
    coef[0] = (r0L * m22 - m12 * r0R) / det;
    coef[1] = (m11 * r0R - m21 * r0L) / det;
    coef[2] = (L[1] * m22 - m12 * Rr[1]) / det;
    coef[3] = (m11 * Rr[1] - m21 * L[1]) / det;
    *Ph = f->P_hom + coef[0] * f->PuL + coef[1] * f->PuR;
    *Pu = coef[2] * f->PuL + coef[3] * f->PuR;
    return BODY_OK;
}

/* faces_stage's phase(x): *out the stage's x, pay w, P, g, F, dG then coef (4) */
static int faces_phase(run_t *R, const faces_t *f, int open, double x, double c, double hF,
                       const double *sh, int mode, double w, double *out, double *pay)
{
    double Ph, Pu;
    int st = faces_affine(R, f, open, x, pay + 5, &Ph, &Pu);
    if (st != BODY_OK) return st;
    if (open) {
        *out = -Ph;
        pay[0] = w; pay[1] = 0.0; pay[2] = 0.0; pay[3] = 0.0; pay[4] = 1.0;
        return BODY_OK;
    }
    return walls_body(R, c, hF, sh, mode, w, Ph, Pu, out, pay);
}

/* faces_phase's arguments but x, for exchange_secant */
typedef struct {
    const faces_t *f;
    int open, mode;
    double c, hF, w;
    const double *sh;
    double *pay;
} faces_ctx_t;

static int faces_phase_at(run_t *R, const void *ctx, double x, double *out)
{
    const faces_ctx_t *a = (const faces_ctx_t *)ctx;
    return faces_phase(R, a->f, a->open, x, a->c, a->hF, a->sh, a->mode, a->w, out, a->pay);
}

/* _layer_stage: the layer's stage without contact flux into *Ylay, S, U; a sink h_T, 0 */
static int faces_layer(run_t *R, layer_t *ly, double *Ylay, double c, double t, double hT,
                       double *S, double *U)
{
    int err = 0, o = ly->o;
    double tf;
    if (!Ylay) {
        *S = hT;
        *U = 0.0;
        return BODY_OK;
    }
    tf = load_at(R->prm, R->code, PRM_FAR_KIND + o, PRM_FAR_VALUE + o, t, &err);
    if (err || !layer_stage(R, ly, c, tf, Ylay)) return BODY_LOAD_ERROR;
    *S = Ylay[0];
    *U = ly->lu[0];
    return BODY_OK;
}

/* Steps 2.-4. of a stage with a wall model per face (faces_stage). uR: the right face's
 * unit response of this stage; the rest as walls_stage. */
static int faces_stage(run_t *R, double *Yx, const double *unit, const double *uR, double c,
                       double t, double hT, double hF, const double *sh, int mode,
                       double P_hom, double wall_hom, double P_unit, double wall_unit,
                       double *Ys)
{
    walls_t *wl = R->walls;
    const double *prm = R->prm, *now = wl->now;
    int s = Ys == R->Y0s ? 0 : 1, o = PRM_ETA_R - PRM_ETA, open = R->open, n = R->n;
    int i, k, st;
    double *Yl = wl->Y[s], *YL = wl->lay[0].nl ? wl->lay[0].lY[s] : NULL;
    double *YR = wl->lay[1].nl ? wl->lay[1].lY[s] : NULL;
    double PuR, uwR, x, out, pay[9], w = 0.0, GL, GR, thL, thR, phiL, phiR, farL = 0.0;
    double farR = 0.0, share, inc[WL_KEYS];
    int varies = prm[open ? PRM_HG_KIND : PRM_HC_KIND] != EXCH_CONSTANT ||
                 prm[(open ? PRM_HG_KIND : PRM_HC_KIND) + o] != EXCH_CONSTANT;
    faces_t f;
    f.Bo = prm[PRM_BI];
    f.hT = hT;
    PuR = faces_dot(R->sx, uR, n);
    f.bRR = faces_right(R, uR);
    f.PuL = P_unit - PuR;
    f.PuR = PuR;
    f.bLR = faces_dot(R->wx, uR, n) - f.bRR; /* θ_R(−1) */
    uwR = faces_right(R, unit);
    f.bRL = uwR - f.bRR;                   /* θ_L(+1) */
    f.bLL = (wall_unit - uwR) - f.bLR;     /* θ_L(−1) */
    f.AR = faces_right(R, Yx);
    f.AL = wall_hom - f.AR;
    f.P_hom = P_hom;
    if ((st = faces_layer(R, &wl->lay[0], YL, c, t, hT, &f.SL, &f.UL)) != BODY_OK) return st;
    if ((st = faces_layer(R, &wl->lay[1], YR, c, t, hT, &f.SR, &f.UR)) != BODY_OK) return st;
    if ((st = stage_velocity(R, open, c, t, hF, sh, &w)) != BODY_OK) return st;
    x = open ? PYMAX(-wl->prior_reaction, 0.0) : PYMAX(wl->prior_p, 0.0);
    {
        faces_ctx_t a = {&f, open, mode, c, hF, w, sh, pay};
        st = faces_phase_at(R, &a, x, &out);
        if (st != BODY_OK) return st;
        if (varies && (st = exchange_secant(R, faces_phase_at, &a, x, &out)) != BODY_OK)
            return st;
    }
    /* pay: w, P, g, F, dG; pay + 5: G0L, G0R, G1L, G1R */
    GL = pay[5] + pay[7] * pay[2];
    GR = pay[6] + pay[8] * pay[2];
    for (i = 0; i < n; ++i) Yx[i] += GL * unit[i]; /* G_L Θ_unit + (G_R − G_L) Θ_R */
    for (i = 0; i < n; ++i) Yx[i] += (GR - GL) * uR[i];
    thL = f.AL + f.bLL * GL + f.bLR * GR;
    thR = f.AR + f.bRL * GL + f.bRR * GR;
    phiL = pay[2] - (GL + f.Bo * (hT - thL));
    phiR = pay[2] - (GR + f.Bo * (hT - thR));
    if (YL) {
        for (i = 0; i <= wl->lay[0].nl; ++i) YL[i] += phiL * wl->lay[0].lu[i];
        farL = layer_far_flux(R, &wl->lay[0], c, YL);
    }
    if (YR) {
        for (i = 0; i <= wl->lay[1].nl; ++i) YR[i] += phiR * wl->lay[1].lu[i];
        farR = layer_far_flux(R, &wl->lay[1], c, YR);
    }
    share = 0.0;
    if (!open) { /* Walls.share of each wall: η g (g: perfect contact) */
        double sL = prm[PRM_PERFECT] != 0.0 ? pay[2] : prm[PRM_ETA] * pay[2];
        double sR = prm[PRM_PERFECT + o] != 0.0 ? pay[2] : prm[PRM_ETA + o] * pay[2];
        share = sL + sR;
    }
    stage_scalars(Ys, sh, pay, c, hF, hT, thL + thR, c * share,
                  c * f.Bo * (2.0 * hT - (thL + thR)), c * ((GL + GR) - share));
    R->reaction = !open ? pay[1] : P_hom + GL * f.PuL + GR * f.PuR;
    inc[0] = 2.0 * pay[2];   /* Fric */
    inc[1] = phiL + phiR;    /* Win */
    inc[2] = farL + farR;    /* Far */
    inc[3] = phiR;           /* WinR */
    inc[4] = farR;           /* FarR */
    for (k = 0; k < WL_KEYS; ++k) {
        Yl[WL_DFRIC + k] = wl->led[k] + c * inc[k];
        Yl[WL_FRIC + k] = now[WL_FRIC + k] + Yl[WL_DFRIC + k];
    }
    return BODY_OK;
}
