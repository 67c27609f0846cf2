/* A primal-dual interior-point solver (Mehrotra predictor-corrector) for banded QPs
 *
 *     min 1/2 x'Hx + q'x   s.t.   l <= A x <= u
 *
 * H symmetric positive definite with lower half-bandwidth b, stored LAPACK-style
 * (Hb[d + (b+1) i] = H[i+d][i]); every row r of A has its nonzeros in the contiguous
 * columns c0[r] .. c0[r]+W-1 (dense row Ar[r*W .. r*W+W-1], zero padded), with
 * c0[r] + W - 1 - c0[r] <= b so the normal matrix H + A'DA stays in the band.
 * Infinite bounds (|l|,|u| >= 1e19) are absent.
 *
 * Used by stewart_plan.planner (Gauss-Newton SQP): the knot-wise structure of the
 * motion-compensation problem makes every Newton system banded, so one iteration
 * costs O(n b^2) instead of a general sparse factorisation.
 */
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BIG 1e19
/* a warm start's complementarity (see bandqp_solve), and the largest slack a row at
   its bound with a tiny multiplier starts with */
#define WARM_MU 0.1
#define WARM_SLACK_CAP 1e-2

/* two doubles in one vector register (GCC/Clang vector extensions: SSE2 on x86-64, NEON
   on arm64); aligned(8) lets it load from any double */
typedef double v2d __attribute__((vector_size(16), aligned(8)));

/* a'b over n terms in four interleaved partial sums: a dot product summed in order is
   bound by the latency of its additions */
static inline double dot(const double *restrict a, const double *restrict b, int64_t n) {
  v2d s0 = {0, 0}, s1 = {0, 0};
  int64_t k = 0;
  for (; k + 4 <= n; k += 4) {
    s0 += *(const v2d *)(a + k) * *(const v2d *)(b + k);
    s1 += *(const v2d *)(a + k + 2) * *(const v2d *)(b + k + 2);
  }
  double s = (s0[0] + s1[0]) + (s0[1] + s1[1]);
  for (; k < n; ++k) s += a[k] * b[k];
  return s;
}

#define NB 4   /* the columns of a block of the band Cholesky */

/* Columns j .. j+nb-1 of the in-place lower band Cholesky, as one block: the block's
   columns are factored with the updates among themselves, then the columns they reach
   beyond the block get their rank-nb update in one sweep (each entry loaded and stored
   once for nb multiply-adds: column by column, the rank-1 updates were bound by those
   loads and stores). */
static int factor_block(int64_t n, int64_t b, double *restrict L, int64_t j, int64_t nb) {
  int64_t ld = b + 1, je = j + nb;
  for (int64_t jj = j; jj < je; ++jj) {
    double *cj = L + ld * jj;
    double d = cj[0];
    if (!(d > 0)) return -1;
    d = sqrt(d);
    cj[0] = d;
    double id = 1.0 / d;
    int64_t m = (n - 1 - jj < b) ? n - 1 - jj : b;
    for (int64_t i = 1; i <= m; ++i) cj[i] *= id;
    for (int64_t k = 1; k <= m && jj + k < je; ++k) {
      double *ck = L + ld * (jj + k);
      double f = cj[k];
      for (int64_t i = k; i <= m; ++i) ck[i - k] -= f * cj[i];
    }
  }
  int64_t cend = je - 1 + b < n - 1 ? je - 1 + b : n - 1;
  for (int64_t c = je; c <= cend; ++c) {
    double *cc = L + ld * c;
    int64_t mc = (n - 1 - c < b) ? n - 1 - c : b;
    if (nb == NB && c - j <= b) {           /* every column of the block reaches c */
      const double *v[NB];
      double f[NB];
      for (int p = 0; p < NB; ++p) { v[p] = L + ld * (j + p) + (c - j - p); f[p] = v[p][0]; }
      int64_t dm = b - (c - j) < mc ? b - (c - j) : mc;
      for (int64_t d = 0; d <= dm; ++d) {
        double s = 0;
        for (int p = 0; p < NB; ++p) s += f[p] * v[p][d];
        cc[d] -= s;
      }
      /* the later columns of the block reach a few rows further */
      for (int p = 1; p < NB; ++p) {
        int64_t d = dm + p;
        if (d > mc) break;
        double s = 0;
        for (int q = p; q < NB; ++q) s += f[q] * v[q][d];
        cc[d] -= s;
      }
    } else {
      for (int64_t jj = j; jj < je; ++jj) {
        int64_t o = c - jj;
        if (o > b) continue;
        const double *v = L + ld * jj + o;
        double f = v[0];
        int64_t dm = b - o < mc ? b - o : mc;
        for (int64_t d = 0; d <= dm; ++d) cc[d] -= f * v[d];
      }
    }
  }
  return 0;
}

static int band_chol(int64_t n, int64_t b, double *L) {
  for (int64_t j = 0; j < n; j += NB)
    if (factor_block(n, b, L, j, n - j < NB ? n - j : NB)) return -1;
  return 0;
}

static void band_solve(int64_t n, int64_t b, const double *L, double *x) {
  int64_t ld = b + 1;
  for (int64_t j = 0; j < n; ++j) {          /* L y = x */
    const double *cj = L + ld * j;
    x[j] /= cj[0];
    int64_t m = (n - 1 - j < b) ? n - 1 - j : b;
    double xj = x[j];
    for (int64_t i = 1; i <= m; ++i) x[j + i] -= cj[i] * xj;
  }
  for (int64_t j = n - 1; j >= 0; --j) {     /* L' x = y */
    const double *cj = L + ld * j;
    int64_t m = (n - 1 - j < b) ? n - 1 - j : b;
    x[j] = (x[j] - dot(cj + 1, x + j + 1, m)) / cj[0];
  }
}

/* y = A x; row r's wid[r] values (to its last nonzero) at Ap + ao[r] */
static void mult_A(int64_t m, const int64_t *restrict ao, const int64_t *restrict c0,
                   const double *restrict Ap, const int64_t *restrict wid,
                   const double *restrict x, double *restrict y) {
  for (int64_t r = 0; r < m; ++r) {
    const double *a = Ap + ao[r];
    const double *xx = x + c0[r];
    y[r] = dot(a, xx, wid[r]);
  }
}

/* y = H x over the diagonals 1..b of H that hold a nonzero (diag[0..nd-1]; a cost
   Hessian couples few of its band's diagonals) */
static void mult_H(int64_t n, int64_t b, const double *restrict Hb, int64_t nd,
                   const int64_t *restrict diag, const double *restrict x, double *restrict y) {
  int64_t ld = b + 1;
  for (int64_t i = 0; i < n; ++i) y[i] = Hb[ld * i] * x[i];
  for (int64_t j = 0; j < n; ++j) {
    const double *cj = Hb + ld * j;
    int64_t m = (n - 1 - j < b) ? n - 1 - j : b;
    for (int64_t k = 0; k < nd && diag[k] <= m; ++k) {
      int64_t d = diag[k];
      y[j + d] += cj[d] * x[j];
      y[j] += cj[d] * x[j + d];
    }
  }
}

static void add_AtDA(double *N, int64_t ld, int64_t m, const int64_t *ao, const int64_t *c0,
                     const double *Ap, const int64_t *wid, const double *D) {
  for (int64_t r = 0; r < m; ++r) {
    double dr = D[r];
    if (dr == 0) continue;
    const double *a = Ap + ao[r];
    int64_t c = c0[r], w = wid[r];
    for (int64_t j = 0; j < w; ++j) {
      double aj = a[j] * dr;
      double *col = N + ld * (c + j);
      for (int64_t i = j; i < w; ++i) col[i - j] += a[i] * aj;
    }
  }
}

#define TILE 8   /* the lanes of add_group's tiles */

/* N[columns j ..] += A_g' D_g A_g for a group of k rows that all start at column j
   and end at column j + wg - 1.  The rows come from Ap, the group's rows packed one
   after the other (stride WP = wg), the array padded at its end.  The sums over the
   group run in a tile of TILE accumulators held in registers, and each entry of N is
   loaded and stored once per group instead of once per row: the rank-1 updates of
   single rows were bound by those loads and stores.  The lanes of a tile past the
   column's end are computed (from the next row's values, or the padding) but not
   stored, and lanes do not mix: they change nothing; a column's last tile is only as
   wide as it needs. */

/* the sums of one tile of 2 NV lanes over the group's rows (NV a constant: the loops
   unroll and the accumulators stay in registers) */
#ifdef __AVX2__
/* with AVX2 the tile's lanes in 4-wide registers (each lane sums its rows in the same
   order as with 2-wide ones: the same bits) */
typedef double v4d __attribute__((vector_size(32), aligned(8)));
static inline __attribute__((always_inline)) void group_tile(
    double *restrict out, int NV, int64_t k, const double *restrict a, int64_t WP,
    int64_t i0, const double *restrict Dg) {
  v4d acc[2] = {{0, 0, 0, 0}, {0, 0, 0, 0}};
  int N4 = (NV + 1) / 2;
  for (int64_t r = 0; r < k; ++r, a += WP) {
    double f = a[0] * Dg[r];
    v4d f4 = {f, f, f, f};
    const v4d *ai = (const v4d *)(a + i0);
    for (int t = 0; t < N4; ++t) acc[t] += ai[t] * f4;
  }
  memcpy(out, acc, sizeof(double) * 2 * NV);
}
#else
static inline __attribute__((always_inline)) void group_tile(
    double *restrict out, int NV, int64_t k, const double *restrict a, int64_t WP,
    int64_t i0, const double *restrict Dg) {
  v2d acc[4] = {{0, 0}, {0, 0}, {0, 0}, {0, 0}};
  for (int64_t r = 0; r < k; ++r, a += WP) {
    double f = a[0] * Dg[r];
    v2d f2 = {f, f};
    const v2d *ai = (const v2d *)(a + i0);
    for (int t = 0; t < NV; ++t) acc[t] += ai[t] * f2;
  }
  memcpy(out, acc, sizeof(double) * 2 * NV);
}
#endif

static void add_group(double *restrict N, int64_t ld, int64_t j, int64_t wg, int64_t k,
                      const double *restrict Ap, int64_t WP, const double *restrict Dg) {
  for (int64_t jj = 0; jj < wg; ++jj) {
    double *col = N + ld * (j + jj);
    int64_t len = wg - jj;
    for (int64_t i0 = 0; i0 < len; i0 += 8) {
      double out[8];
      int64_t tl = len - i0 < 8 ? len - i0 : 8;
      /* the last tile of a column only as wide as it needs (in pairs of lanes) */
      switch ((tl + 1) / 2) {
        case 4: group_tile(out, 4, k, Ap + jj, WP, i0, Dg); break;
        case 3: group_tile(out, 3, k, Ap + jj, WP, i0, Dg); break;
        case 2: group_tile(out, 2, k, Ap + jj, WP, i0, Dg); break;
        default: group_tile(out, 1, k, Ap + jj, WP, i0, Dg); break;
      }
      for (int64_t t = 0; t < tl; ++t) col[i0 + t] += out[t];
    }
  }
}

/* y[c ..] += A_g' f_g over the groups' rows (group g: rows gstart[g] .. gend[g]-1,
   first column gcol[g], width gw[g]; f the rows' weights, a zero weight adds nothing).
   Each entry of y is loaded and stored once per group and its sum kept in a register
   while the group's rows add to it in their order: the operations of adding the rows
   one after the other, in the same order (the same bits), without each row's loads of
   y waiting on the last row's stores.  Empty rows belong to no group and add nothing. */
static void scatter_groups(double *restrict y, int64_t ng, const int64_t *restrict gstart,
                           const int64_t *restrict gend,
                           const int64_t *restrict gcol, const int64_t *restrict gw,
                           const double *restrict Ap, const int64_t *restrict ao,
                           const double *restrict f) {
  for (int64_t g = 0; g < ng; ++g) {
    int64_t p0 = gstart[g], p1 = gend[g], w = gw[g];
    double *yy = y + gcol[g];
    const double *A0 = Ap + ao[p0] - w * p0;      /* row p of the group at A0 + w p */
    int64_t j = 0;
    for (; j + 8 <= w; j += 8) {
      v2d s0 = *(v2d *)(yy + j), s1 = *(v2d *)(yy + j + 2);
      v2d s2 = *(v2d *)(yy + j + 4), s3 = *(v2d *)(yy + j + 6);
      for (int64_t p = p0; p < p1; ++p) {
        double fp = f[p];
        if (fp == 0) continue;
        v2d f2 = {fp, fp};
        const double *a = A0 + w * p + j;
        s0 += *(const v2d *)a * f2;
        s1 += *(const v2d *)(a + 2) * f2;
        s2 += *(const v2d *)(a + 4) * f2;
        s3 += *(const v2d *)(a + 6) * f2;
      }
      *(v2d *)(yy + j) = s0; *(v2d *)(yy + j + 2) = s1;
      *(v2d *)(yy + j + 4) = s2; *(v2d *)(yy + j + 6) = s3;
    }
    for (; j + 2 <= w; j += 2) {
      v2d s0 = *(v2d *)(yy + j);
      for (int64_t p = p0; p < p1; ++p) {
        double fp = f[p];
        if (fp == 0) continue;
        v2d f2 = {fp, fp};
        s0 += *(const v2d *)(A0 + w * p + j) * f2;
      }
      *(v2d *)(yy + j) = s0;
    }
    for (; j < w; ++j) {
      double s0 = yy[j];
      for (int64_t p = p0; p < p1; ++p)
        if (f[p] != 0) s0 += A0[w * p + j] * f[p];
      yy[j] = s0;
    }
  }
}

/* N = H + A'DA and its band Cholesky in one sweep over the columns: before the block of
   columns j .. j+NB-1 is factored, the columns it updates are initialised from H and the
   rows that start in the block are added (rows only touch columns >= their start, which
   are not factored yet, and the sums commute).  One pass over N and A instead of three
   keeps the work in cache for long horizons.  The rows are sorted by first column and
   width: Ap holds them (row p at ao[p], see add_group) and D their weights in that
   order; group g (the rows of one first column gcol[g] and one width gw[g]) is rows
   gstart[g] .. gend[g]-1 (empty rows, of width 0, belong to no group). */
static int assemble_factor(int64_t n, int64_t b, const double *Hb, double *N, int64_t ng,
                           const int64_t *gstart, const int64_t *gend, const int64_t *gcol,
                           const int64_t *gw, const double *Ap, const int64_t *ao,
                           const double *D) {
  int64_t ld = b + 1, init = 0, g = 0;
  for (int64_t j = 0; j < n; j += NB) {
    int64_t nb = n - j < NB ? n - j : NB, je = j + nb;
    int64_t need = je - 1 + b < n ? je - 1 + b : n - 1;
    for (; init <= need; ++init) memcpy(N + ld * init, Hb + ld * init, sizeof(double) * ld);
    for (; g < ng && gcol[g] < je; ++g) {
      int64_t p0 = gstart[g], k = gend[g] - p0;
      add_group(N, ld, gcol[g], gw[g], k, Ap + ao[p0], gw[g], D + p0);
    }
    if (factor_block(n, b, N, j, nb)) return -1;
  }
  return 0;
}

/* returns 0 converged, 1 max iterations, 2 factorisation failed, 3 non-finite values,
   4 no memory for the workspace.

   With rho > 0 the rows are elastic (an l1 penalty, as in Sl1QP methods): each side
   of a row r gets a variable t >= 0 that lets it give way, l - t_l <= a_r x <= u + t_u,
   at the cost rho (t_l + t_u).  The QP is then feasible whatever its linearisation, and
   for rho above the multipliers its solution is the hard QP's whenever that one is
   feasible.  t and its multiplier y = rho - z are eliminated row by row: the normal
   matrix keeps its band, with the weight 1 / (s/z + t/y) instead of z/s.

   The per-row work is written for speed: the reciprocals 1/z and 1/y are formed once per
   iteration and serve both passes; the step-length tests divide only when a bound
   shortens the step; the products with A stop at a row's last nonzero and are fused
   with the row loops that use them.  A side without a bound keeps s = 1, z = t = y = 0
   and zero steps, so the sums over the sides (mu, the predicted mu) need no branch.

   With reg (m values >= 0, or NULL) row r is also *quadratically* elastic: each side may
   give way by t at the cost t^2 / (2 reg[r]) (a dead band of the cost: l <= a'x <= u
   costs nothing, beyond it the distance squared / (2 reg)).  Stationarity in t gives
   t = reg z, so t is eliminated as a primal regularisation: the row's residual gains
   reg z and its weight becomes 1 / (s/z + reg) (+ t/y when also l1-elastic). */

/* Step of one side (lower or upper) of a row: on entry *dz holds the complementarity
   target c; out come dz = w + sgn E a'dx, ds and, for elastic rows, dy and dt; the
   largest primal (ap) and dual (ad) step lengths shrink to keep every variable
   positive.  sgn is -1 for a lower and +1 for an upper bound. */
static inline __attribute__((always_inline)) void side_step(
    double sgn, double E, double adx, double w, double s, double z, double iz, double y,
    double iy, double t, double ct, double *ds, double *dz, double *dy, double *dt,
    int elastic, double rho, double *ap, double *ad) {
  double c = *dz;
  double dzr = w + sgn * E * adx;
  double dsr = (c - s * dzr) * iz;
  *dz = dzr;
  *ds = dsr;
  if (s + *ap * dsr < 0) { double v = -s / dsr; if (v < *ap) *ap = v; }
  if (z + *ad * dzr < 0) { double v = -z / dzr; if (v < *ad) *ad = v; }
  if (elastic) {
    double dyr = -(z + y - rho) - dzr;
    double dtr = (ct - t * dyr) * iy;
    *dy = dyr;
    *dt = dtr;
    if (t + *ap * dtr < 0) { double v = -t / dtr; if (v < *ap) *ap = v; }
    if (y + *ad * dyr < 0) { double v = -y / dyr; if (v < *ad) *ad = v; }
  }
}

#define MAXF(acc, v) do { double v_ = (v); if (v_ > (acc)) (acc) = v_; } while (0)

/* One side of a row in the residual sweep: its primal residual (lower, sgn = -1:
   a'x + t - s - l + reg z; upper, sgn = +1: a'x + s - t - u - reg z) into *res, the
   reciprocals of z and y, the largest residuals so far, and the side's weight
   E = 1/(s/z + t/y + reg) in the normal matrix (returned). */
static inline __attribute__((always_inline)) double side_residual(
    double sgn, double Ax, double bound, double s, double z, double t, double y, double rg,
    int elastic, double rho, double *res, double *iz_out, double *iy_out, double *chk,
    double *rpn, double *rdy) {
  double v = Ax - bound - sgn * (t - s + rg * z);
  *res = v;
  *chk += v;
  MAXF(*rpn, fabs(v));
  double iz = 1.0 / z;
  *iz_out = iz;
  if (elastic) {
    MAXF(*rdy, fabs(z + y - rho));
    double iy = 1.0 / y;
    *iy_out = iy;
    return 1.0 / (s * iz + t * iy + rg);
  }
  return 1.0 / (s * iz + rg);
}

/* The solver's arrays come from one workspace per thread, kept between calls and grown
   to the largest QP seen (freed when the thread ends, or by bandqp_release, which the
   planner calls at the end of a plan).  Allocated and freed per call, the large arrays
   (about 75 values per row) go back to the system at every free and come back as
   fresh pages the kernel zeroes: about 1,100 page faults per QP on the worst corpus
   case's QPs. */
typedef struct { void *p; size_t cap; } workspace;
static pthread_key_t ws_key;
static pthread_once_t ws_once = PTHREAD_ONCE_INIT;
static void ws_release(void *w) { free(((workspace *)w)->p); free(w); }
static void ws_make_key(void) { pthread_key_create(&ws_key, ws_release); }

static void *workspace_get(size_t bytes) {
  pthread_once(&ws_once, ws_make_key);
  workspace *w = pthread_getspecific(ws_key);
  if (!w) {
    w = calloc(1, sizeof *w);
    if (!w || pthread_setspecific(ws_key, w)) { free(w); return NULL; }
  }
  if (w->cap < bytes) {
    free(w->p);
    w->p = malloc(bytes);
    w->cap = w->p ? bytes : 0;
  }
  return w->p;
}

/* Frees the calling thread's workspace (a plan's last QP may have been large); the
   next solve makes a new one. */
void bandqp_release(void) {
  pthread_once(&ws_once, ws_make_key);
  workspace *w = pthread_getspecific(ws_key);
  if (w) {
    free(w->p);
    w->p = NULL;
    w->cap = 0;
  }
}

/* Row r's step: primal lengths a (slacks s, elastic t), dual b (multipliers z, y);
   absent sides have zero steps. */
static inline __attribute__((always_inline)) void take_step(
    int64_t r, double a, double b, double *restrict sl, double *restrict zl,
    double *restrict tl, double *restrict yl, double *restrict su, double *restrict zu,
    double *restrict tu, double *restrict yu, const double *restrict dsl,
    const double *restrict dzl, const double *restrict dtl, const double *restrict dyl,
    const double *restrict dsu, const double *restrict dzu, const double *restrict dtu,
    const double *restrict dyu) {
  sl[r] += a * dsl[r]; zl[r] += b * dzl[r]; tl[r] += a * dtl[r]; yl[r] += b * dyl[r];
  su[r] += a * dsu[r]; zu[r] += b * dzu[r]; tu[r] += a * dtu[r]; yu[r] += b * dyu[r];
}

int bandqp_solve(int64_t n, int64_t b, const double *Hb, const double *q, int64_t m, int64_t W,
                 const int64_t *c0, const double *Ar, const double *l, const double *u,
                 double *x, double *zl_out, double *zu_out, double tol, int64_t max_iter,
                 int64_t *iters_out, int64_t warm, double rho, double *viol_out,
                 const double *reg) {
  int64_t ld = b + 1;
  int elastic = rho > 0;
  size_t mm = sizeof(double) * (m ? m : 1);
  size_t m1 = m ? m : 1;
  int64_t nc = (n > W ? n : W) + 2;  /* the counting sorts' bins */
  double *N, *rd, *rhs, *dx, *tmp, *fw, *Ax, *sl, *su, *zl, *zu, *side, *D, *Ap, *ls, *us;
  double *rs = NULL, *xb, *zlb, *zub;
  char *hl, *hu;
  int64_t *wid, *order, *diag, *gstart, *gend, *gcol, *gw, *cnt, *byw, *cs, *ws, *ao;
  {  /* carve the arrays out of the workspace (64-byte aligned): a first pass sizes it */
    uintptr_t base = 0, cur = 0;
    size_t need = 0;
    for (int pass = 0; pass < 2; ++pass) {
      cur = base;
#define TAKE(ptr, T, count) do { size_t b_ = (sizeof(T) * (size_t)(count) + 63) & ~(size_t)63; \
        ptr = (T *)cur; cur += b_; if (!pass) need += b_; } while (0)
      TAKE(N, double, ld * n); TAKE(rd, double, n); TAKE(rhs, double, n);
      TAKE(dx, double, n); TAKE(tmp, double, n); TAKE(xb, double, n);
      TAKE(fw, double, m1); TAKE(Ax, double, m1); TAKE(sl, double, m1);
      TAKE(su, double, m1); TAKE(zl, double, m1); TAKE(zu, double, m1); TAKE(D, double, m1);
      TAKE(ls, double, m1); TAKE(us, double, m1);
      TAKE(zlb, double, m1); TAKE(zub, double, m1);
      if (reg) TAKE(rs, double, m1);
      TAKE(side, double, (size_t)24 * m1); TAKE(Ap, double, (size_t)W * m1 + 2 * TILE);
      TAKE(hl, char, m1); TAKE(hu, char, m1);
      TAKE(wid, int64_t, m1); TAKE(order, int64_t, m1); TAKE(diag, int64_t, b + 1);
      TAKE(gstart, int64_t, m1 + 1); TAKE(gend, int64_t, m1); TAKE(gcol, int64_t, m1);
      TAKE(gw, int64_t, m1);
      TAKE(cnt, int64_t, nc); TAKE(byw, int64_t, m1); TAKE(cs, int64_t, m1);
      TAKE(ws, int64_t, m1); TAKE(ao, int64_t, m1);
#undef TAKE
      if (!pass) {
        void *w = workspace_get(need + 64);
        if (!w) return 4;
        base = ((uintptr_t)w + 63) & ~(uintptr_t)63;
      }
    }
  }
  /* the 24 per-row vectors of the two sides' slacks, multipliers and steps, zeroed: one
     block of m1 doubles each, SIDE(k) the k-th */
  memset(side, 0, sizeof(double) * 24 * m1);
#define SIDE(k) (side + (size_t)(k) * m1)
  double *dsl = SIDE(0), *dsu = SIDE(1), *dzl = SIDE(2), *dzu = SIDE(3), *tl = SIDE(4);
  double *tu = SIDE(5), *yl = SIDE(6), *yu = SIDE(7), *dtl = SIDE(8), *dtu = SIDE(9);
  double *dyl = SIDE(10), *dyu = SIDE(11), *ctl = SIDE(12), *ctu = SIDE(13), *wl = SIDE(14);
  double *wu = SIDE(15), *El = SIDE(16), *Eu = SIDE(17), *izl = SIDE(18), *izu = SIDE(19);
  double *iyl = SIDE(20), *iyu = SIDE(21), *rl = SIDE(22), *ru = SIDE(23);
#undef SIDE
  int64_t nd = 0;
  for (int64_t d = 1; d <= b; ++d) {       /* the diagonals of H that hold a nonzero */
    int64_t any = 0;
    for (int64_t j = 0; j + d < n && !any; ++j) any = Hb[ld * j + d] != 0;
    if (any) diag[nd++] = d;
  }
  for (int64_t r = 0; r < m; ++r) {      /* row width up to its last nonzero */
    int64_t w = W;
    while (w > 0 && Ar[W * r + w - 1] == 0) --w;
    wid[r] = w;
  }
  int64_t ng = 0;
  {  /* rows by first column and width (two stable counting sorts), and their groups */
    memset(cnt, 0, sizeof(int64_t) * nc);
    for (int64_t r = 0; r < m; ++r) cnt[wid[r] + 1]++;
    for (int64_t i = 0; i <= W; ++i) cnt[i + 1] += cnt[i];
    for (int64_t r = 0; r < m; ++r) byw[cnt[wid[r]]++] = r;
    memset(cnt, 0, sizeof(int64_t) * nc);
    for (int64_t r = 0; r < m; ++r) cnt[c0[r] + 1]++;
    for (int64_t i = 0; i < n; ++i) cnt[i + 1] += cnt[i];
    for (int64_t p = 0; p < m; ++p) order[cnt[c0[byw[p]]]++] = byw[p];
    for (int64_t p = 0; p < m; ++p) {
      int64_t r = order[p];
      if (wid[r] == 0) continue;            /* an empty row adds nothing */
      if (!(ng > 0 && gcol[ng - 1] == c0[r] && gw[ng - 1] == wid[r] && gstart[ng] == p)) {
        gstart[ng] = p; gcol[ng] = c0[r]; gw[ng] = wid[r]; ++ng;
      }
      gstart[ng] = p + 1;           /* where the last group would go on */
      gend[ng - 1] = p + 1;
    }
  }
  /* Every row-wise array from here on is in that sorted order (row p is order[p]), so
     the sweeps over the rows walk along the columns: the products with A and A' stay
     in cache.  Ap holds the rows packed, each to its last nonzero (row p at ao[p]): on
     the planner's QPs a knot row is 24 wide in windows of 30, and the sweeps over Ap
     are most of the memory an iteration reads.  add_group's tiles read up to TILE
     values past a row's end: the next rows, or the zero padding at the end. */
  int64_t off = 0;
  for (int64_t p = 0; p < m; ++p) {
    int64_t r = order[p];
    ao[p] = off;
    memcpy(Ap + off, Ar + W * r, sizeof(double) * wid[r]);
    off += wid[r];
    cs[p] = c0[r]; ws[p] = wid[r]; ls[p] = l[r]; us[p] = u[r];
    if (reg) rs[p] = reg[r];
  }
  memset(Ap + off, 0, sizeof(double) * 2 * TILE);
  int status = 1;
  int64_t it = 0, ncomp = 0;
  double best = INFINITY;
  int64_t it_best = 0;
  int debug = getenv("BANDQP_DEBUG") != NULL;
  double qn = 0;
  for (int64_t i = 0; i < n; ++i) qn = fmax(qn, fabs(q[i]));
  mult_A(m, ao, cs, Ap, ws, x, Ax);
  /* A cold start's multipliers: of elastic rows a tenth of the penalty, whose box
     [0, rho] holds them.  Started at 1, the rows that end up at their bounds (with
     multipliers of 1e4 .. rho) spent a QP's first 10-25 iterations on steps of 1e-6 .. 1e-1:
     on QPs captured from the benchmark and four hard corpus cases, 21 % (benchmark) and
     16-29 % fewer iterations (with the slacks pushed 0.1 instead of 0.01 in). */
  double z_cold = elastic ? 0.1 * rho : 1.0;
  for (int64_t r = 0; r < m; ++r) {
    hl[r] = ls[r] > -BIG;
    hu[r] = us[r] < BIG;
    /* the cold start; a warm start replaces every present side's values below */
    const double push = 1e-1;
    zl[r] = hl[r] ? z_cold : 0.0;
    zu[r] = hu[r] ? z_cold : 0.0;
    if (elastic) {
      if (hl[r]) { zl[r] = fmin(zl[r], 0.5 * rho); yl[r] = rho - zl[r]; }
      if (hu[r]) { zu[r] = fmin(zu[r], 0.5 * rho); yu[r] = rho - zu[r]; }
      /* the elastic variable of a side within its bound starts at push z/y, which puts
         its complementarity t y at push z, as for a side pushed push into the interior
         (t = push gave t y = push rho: a start far off the central path, whose first
         steps were a few 1e-4 long). */
      double tp_l = hl[r] ? push * zl[r] / yl[r] : 0, tp_u = hu[r] ? push * zu[r] / yu[r] : 0;
      /* a row beyond its bound starts given way by that much more */
      tl[r] = hl[r] ? fmax(ls[r] - Ax[r], 0) + tp_l : 0;
      tu[r] = hu[r] ? fmax(Ax[r] - us[r], 0) + tp_u : 0;
    }
    sl[r] = hl[r] ? fmax(Ax[r] + tl[r] - ls[r], push) : 1.0;
    su[r] = hu[r] ? fmax(us[r] - Ax[r] + tu[r], push) : 1.0;
    ncomp += (hl[r] + hu[r]) * (elastic ? 2 : 1);
  }
  if (warm) {
    /* A warm start centred: every side's complementarity s z (and t y) at least
       WARM_MU, the multipliers of the similar QP kept where they are larger.  Pushed
       1e-4 in with those multipliers, the products spanned 1e-8 (rows far inside) to
       10 (rows at their bounds, z ~ 1e5): the first 5-8 steps were 1e-4 to 1e-1 long,
       and a warm QP took 14 iterations where 8 do now.  WARM_MU 0.1 (1e-3 to 1: 0.91
       of the QP work at 0.1, 0.93-0.95 else, on 20 median and hard corpus cases,
       with the SQP's warm starts from steps below 0.1). */
    const double wmu = WARM_MU, wcap = WARM_SLACK_CAP;
    for (int64_t r = 0; r < m; ++r) {
      for (int side = 0; side < 2; ++side) {
        if (!(side ? hu[r] : hl[r])) continue;
        double *S = side ? su + r : sl + r, *Z = side ? zu + r : zl + r;
        double *T = side ? tu + r : tl + r, *Y = side ? yu + r : yl + r;
        double viol = side ? fmax(Ax[r] - us[r], 0) : fmax(ls[r] - Ax[r], 0);
        double slack = side ? us[r] - Ax[r] : Ax[r] - ls[r];
        double zc = fmax(side ? zu_out[order[r]] : zl_out[order[r]], 1e-8);
        if (elastic) zc = fmin(zc, 0.5 * rho);
        double rg = rs ? rs[r] : 0, t, sv;
        if (rg > 0) {
          /* A quadratically elastic row (a dead band's) gives way by reg z at its
             multiplier z, and its residual a'x - l + t - s + reg z (lower side) counts
             that: the l1 give-way t takes only what reg z leaves, and z is the least
             z >= zc with s z >= WARM_MU at s = slack + t + reg z (the root of
             reg z^2 + (slack + t) z = WARM_MU), so the start has no primal residual.
             With the violation in t and s as for a hard row and z raised to WARM_MU /
             WARM_SLACK_CAP, it started reg z off (12 on a small QP whose rows give way
             by 1.6), and on the corpus's cases with a dead band a warm QP took
             1.5-2.5x the interior-point iterations of a cold one. */
          t = elastic ? fmax(viol - rg * zc, 0) : 0;
          double base = slack + t, zz = zc;
          if ((base + rg * zc) * zc < wmu) {     /* the root, without cancellation */
            double q = sqrt(base * base + 4 * rg * wmu);
            zz = base >= 0 ? 2 * wmu / (base + q) : (q - base) / (2 * rg);
          }
          if (elastic) zz = fmin(zz, 0.5 * rho);
          sv = fmax(base + rg * zz, fmin(wmu / zz, wcap));
          *Z = zz;
        } else {
          t = elastic ? viol : 0;
          sv = fmax(slack + t, fmin(wmu / zc, wcap));
          *Z = fmax(zc, wmu / sv);
        }
        if (elastic) { *Z = fmin(*Z, 0.5 * rho); *Y = rho - *Z; *T = t + wmu / *Y; sv += wmu / *Y; }
        *S = sv;
      }
    }
  }
  if (ncomp == 0) ncomp = 1;
  /* The last step of the rows' variables (lengths sa, sb) is taken in the next
     residual sweep, row by row, instead of in a sweep of its own: the same operations
     on each row before it is read, one pass over 16 of the row-wise arrays less per
     iteration. */
  int pending = 0;
  double sa = 0, sb = 0;
  for (it = 0; it < max_iter; ++it) {
    /* residuals: rd = Hx + q - A'(zl - zu), and Ax */
    mult_H(n, b, Hb, nd, diag, x, rd);
    double dscale = 1 + qn;                         /* size of the terms of rd */
    for (int64_t i = 0; i < n; ++i) MAXF(dscale, fabs(rd[i]));
    for (int64_t i = 0; i < n; ++i) rd[i] += q[i];
    /* one sweep over the rows (with the rows sorted, 0.92 of the time of two sweeps in
       the caller's order on the largest QPs of log__level4_1): Ax, A'(zu - zl),
       the primal residuals, mu, and (used only if the iteration goes on) the weights
       E = 1/(s/z + t/y) of the normal matrix and the reciprocals of z and y */
    double rdn = 0, rpn = 0, mu = 0, rdy = 0, chk = 0;
    memset(tmp, 0, sizeof(double) * n);
    for (int64_t r = 0; r < m; ++r) {
      if (pending) take_step(r, sa, sb, sl, zl, tl, yl, su, zu, tu, yu, dsl, dzl, dtl, dyl, dsu,
                             dzu, dtu, dyu);
      const double *a = Ap + ao[r];
      int64_t wr = ws[r];
      double Axr = dot(a, x + cs[r], wr);
      Ax[r] = Axr;
      fw[r] = zu[r] - zl[r];     /* A'(zu - zl) after the sweep (scatter_groups) */
      double el = 0, eu = 0, rg = rs ? rs[r] : 0;
      if (hl[r]) el = side_residual(-1.0, Axr, ls[r], sl[r], zl[r], tl[r], yl[r], rg, elastic,
                                    rho, rl + r, izl + r, iyl + r, &chk, &rpn, &rdy);
      if (hu[r]) eu = side_residual(1.0, Axr, us[r], su[r], zu[r], tu[r], yu[r], rg, elastic,
                                    rho, ru + r, izu + r, iyu + r, &chk, &rpn, &rdy);
      /* absent sides: s = 1, z = t = y = 0 add nothing */
      mu += sl[r] * zl[r] + tl[r] * yl[r];
      mu += su[r] * zu[r] + tu[r] * yu[r];
      El[r] = el;
      Eu[r] = eu;
      D[r] = el + eu;
    }
    pending = 0;
    scatter_groups(tmp, ng, gstart, gend, gcol, gw, Ap, ao, fw);
    for (int64_t i = 0; i < n; ++i) { MAXF(dscale, fabs(tmp[i])); rd[i] += tmp[i]; }
    for (int64_t i = 0; i < n; ++i) { MAXF(rdn, fabs(rd[i])); chk += rd[i]; }
    if (elastic) MAXF(rdn, rdy * dscale / (1 + rho));
    mu /= ncomp;
    /* the maxima drop a NaN: the sums test for one, or a blown-up iterate would look
       converged */
    if (!isfinite(chk) || !isfinite(mu) || !isfinite(rdn)) { status = 3; break; }
    if (debug) fprintf(stderr, "it %ld rd %.3e rp %.3e mu %.3e\n", it, rdn, rpn, mu);
    if (rdn <= tol * dscale && rpn <= tol && mu <= tol) { status = 0; break; }
    /* keep the best iterate: once mu is tiny the Newton systems lose their digits and
       the iterates can wander off, so a stall ends on the best point seen */
    double merit = fmax(fmax(rdn / dscale, rpn), mu);
    if (merit < 0.5 * best) it_best = it;        /* real progress */
    if (it - it_best > 12 && best <= 1e3 * tol) break;   /* stalled near the solution */
    if (merit < best) {
      best = merit;
      memcpy(xb, x, sizeof(double) * n);
      memcpy(zlb, zl, mm);
      memcpy(zub, zu, mm);
    }
    /* normal matrix N = H + A' D A, D = E_l + E_u */
    int ok = assemble_factor(n, b, Hb, N, ng, gstart, gend, gcol, gw, Ap, ao, D) == 0;
    /* Near the solution z/s spans many decades and the pivots can lose all their
       digits: retry with a growing diagonal shift (a proximal term), which only
       slows the step down. */
    double dmax = 0;
    if (!ok) {
      memcpy(N, Hb, sizeof(double) * ld * n);
      add_AtDA(N, ld, m, ao, cs, Ap, ws, D);
      for (int64_t i = 0; i < n; ++i) dmax = fmax(dmax, N[ld * i]);
    }
    for (double shift = 1e-12 * dmax; !ok && shift < 1e-2 * dmax; shift *= 100) {
      memcpy(N, Hb, sizeof(double) * ld * n);
      add_AtDA(N, ld, m, ao, cs, Ap, ws, D);
      for (int64_t i = 0; i < n; ++i) N[ld * i] += shift;
      ok = band_chol(n, b, N) == 0;
      if (debug) fprintf(stderr, "  retry with shift %.3e: %s\n", shift, ok ? "ok" : "failed");
    }
    if (!ok) { status = 2; break; }
    double sigma_mu = 0.0;
    for (int pass = 0; pass < 2; ++pass) {
      /* complementarity targets c = -s z + sigma mu (- ds_aff dz_aff); the step of a
         side is dz = w - E (+-a dx), w from the eliminated s, t and y */
      for (int64_t i = 0; i < n; ++i) rhs[i] = -rd[i];
      for (int64_t r = 0; r < m; ++r) {  /* ... and rhs = -rd + A'w after the sweep */
        double cl = 0, cu = 0, wlr = 0, wur = 0;
        if (hl[r]) {
          cl = -sl[r] * zl[r] + sigma_mu - (pass ? dsl[r] * dzl[r] : 0);
          double e = cl * izl[r] - rl[r];
          if (elastic) {
            double ct = -tl[r] * yl[r] + sigma_mu - (pass ? dtl[r] * dyl[r] : 0);
            ctl[r] = ct;
            e -= (ct + tl[r] * (zl[r] + yl[r] - rho)) * iyl[r];
          }
          wlr = El[r] * e;
        }
        if (hu[r]) {
          cu = -su[r] * zu[r] + sigma_mu - (pass ? dsu[r] * dzu[r] : 0);
          double e = cu * izu[r] + ru[r];
          if (elastic) {
            double ct = -tu[r] * yu[r] + sigma_mu - (pass ? dtu[r] * dyu[r] : 0);
            ctu[r] = ct;
            e -= (ct + tu[r] * (zu[r] + yu[r] - rho)) * iyu[r];
          }
          wur = Eu[r] * e;
        }
        wl[r] = wlr;
        wu[r] = wur;
        dzl[r] = cl;   /* keep the targets */
        dzu[r] = cu;
        fw[r] = wlr - wur;
      }
      scatter_groups(rhs, ng, gstart, gend, gcol, gw, Ap, ao, fw);
      memcpy(dx, rhs, sizeof(double) * n);
      band_solve(n, b, N, dx);
      double ap = 1.0, ad = 1.0;
      for (int64_t r = 0; r < m; ++r) {  /* a'dx and the steps of the row's sides */
        double adx = dot(Ap + ao[r], dx + cs[r], ws[r]);
        if (hl[r]) side_step(-1.0, El[r], adx, wl[r], sl[r], zl[r], izl[r], yl[r], iyl[r],
                             tl[r], ctl[r], dsl + r, dzl + r, dyl + r, dtl + r, elastic, rho,
                             &ap, &ad);
        if (hu[r]) side_step(1.0, Eu[r], adx, wu[r], su[r], zu[r], izu[r], yu[r], iyu[r],
                             tu[r], ctu[r], dsu + r, dzu + r, dyu + r, dtu + r, elastic, rho,
                             &ap, &ad);
      }
      if (pass == 0) {
        double a = ap, bd = ad, mua = 0;
        for (int64_t r = 0; r < m; ++r)   /* absent sides add 0 */
          mua += (sl[r] + a * dsl[r]) * (zl[r] + bd * dzl[r])
               + (tl[r] + a * dtl[r]) * (yl[r] + bd * dyl[r])
               + (su[r] + a * dsu[r]) * (zu[r] + bd * dzu[r])
               + (tu[r] + a * dtu[r]) * (yu[r] + bd * dyu[r]);
        mua /= ncomp;
        double sg = mua / mu;
        sigma_mu = fmax(sg * sg * sg * mu, 0.1 * tol);
        continue;
      }
      /* separate primal and dual step lengths: one step for both (the smaller) was
         cut by whichever side blocked, often to a tenth of the other, and mu fell by
         only 2x per iteration; apart, 11 % fewer QP iterations over the corpus (geometric
         mean; none failed).  Gondzio's centrality correctors cut another 22 %, but each
         costs a pass over the rows, which is most of an iteration here: no faster. */
      double a = fmin(1.0, 0.995 * ap), bd = fmin(1.0, 0.995 * ad);
      if (debug) fprintf(stderr, "  ap %.3e ad %.3e sigma_mu %.3e\n", ap, ad, sigma_mu);
      for (int64_t i = 0; i < n; ++i) x[i] += a * dx[i];
      pending = 1;                    /* the rows' step: in the next residual sweep */
      sa = a;
      sb = bd;
    }
  }
  if (pending)                        /* the iteration limit: take the last step now */
    for (int64_t r = 0; r < m; ++r)
      take_step(r, sa, sb, sl, zl, tl, yl, su, zu, tu, yu, dsl, dzl, dtl, dyl, dsu, dzu, dtu, dyu);
  if (status == 1 && best <= 1e3 * tol) {   /* stalled at the solution's accuracy limit */
    memcpy(x, xb, sizeof(double) * n);
    memcpy(zl, zlb, mm);
    memcpy(zu, zub, mm);
    status = 0;
  }
  for (int64_t i = 0; i < n && status == 0; ++i)
    if (!isfinite(x[i])) status = 3;
  if (viol_out) {  /* how far the (linearised) rows give way at the end */
    double v = 0;
    mult_A(m, ao, cs, Ap, ws, x, Ax);
    for (int64_t r = 0; r < m; ++r) {
      if (hl[r]) v = fmax(v, ls[r] - Ax[r]);
      if (hu[r]) v = fmax(v, Ax[r] - us[r]);
    }
    *viol_out = v;
  }
  /* the multipliers back in the caller's row order */
  if (zl_out) for (int64_t p = 0; p < m; ++p) zl_out[order[p]] = zl[p];
  if (zu_out) for (int64_t p = 0; p < m; ++p) zu_out[order[p]] = zu[p];
  *iters_out = it;
  return status;
}
