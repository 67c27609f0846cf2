/* The transcription's constraint rows in C, for the SQP and the causal controller.
 *
 * band_rows (Transcription.band_rows): the SQP's selected rows linearised at x, as the
 * banded QP wants them: each row's value and its window of W values from its first
 * column c0[r].  Each SQP iteration linearises up to ~25k rows on a 15 s sea state; the
 * numpy path (g_values, jacobian_triplets, row_windows) builds (rows, 4, 6) blocks,
 * flattens, filters and scatters them: a fifth of a benchmark solve.
 *
 * mpc_rows (RecedingHorizonMPC.rows_c): the MPC's few hundred rows straight to rows of
 * A R^-1 (the QP in u = R x), written transposed: AuT[j * ld + row], rows n_rows ..
 * n_rows_max - 1 zero; lb, ub (n_rows,) the linearised bounds lo - g + A x, hi - g + A x
 * (in x and u alike).  The numpy path was most of a tick's time, and its threaded BLAS
 * product stalled when the other core was busy: this is one single-threaded loop.
 *
 * row_values (Transcription.all_row_values): every row's normalised violation, for the
 * row selection of both (one pass instead of a dozen numpy calls over (K, n_knot)).
 *
 * Knot row (k, c), scaled by 1/gsc[c]: value g[k, c]; gradient on free control point
 * cps[k, i], DOF d: w0[k, i] J[k, c, d] + w1[k, i] J[k, c, 6 + d] + w2[k, i] J[k, c, 12 + d].
 * Interval row (k, side, leg): the sum over the two knots t = k, k + 1 of c_0 g_0 + c_1 g_1
 * + c_2 g_2 of that leg (c = jc[side], 6 coefficients, already divided by the jerk scale;
 * g_i the knot rows in the columns ic[6 side + 3 t + i] + leg: length, speed and
 * acceleration for the jerk rows), and its gradient the same combination of the three
 * rows' gradients.
 *
 * colof (ncp,): 6 x (index of the free control point), or -1 for a fixed one.
 * band_rows writes vals (nk + nj,) and Ar (nk + nj, W) row-major, zero outside the row's
 * nonzeros, and returns 0, or 1 when a nonzero falls outside its row's window (nothing
 * is wrong with the numbers then, the caller's windows are: it takes the numpy path). */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* One knot's part of an interval row of leg `leg`: c_0 g_0 + c_1 g_1 + c_2 g_2 at knot k
   (cl: the three coefficients, col: the three columns) and, into grad (18,), the same
   combination of the rows' dg/dy */
static double jerk_part(int64_t k, int64_t leg, const double *cl, int64_t n_knot,
                        const double *g, const double *J, const int64_t *col,
                        double *grad) {
  int64_t rl = k * n_knot + col[0] + leg, rv = k * n_knot + col[1] + leg,
          ra = k * n_knot + col[2] + leg;
  for (int i = 0; i < 18; ++i)
    grad[i] = cl[0] * J[18 * rl + i] + cl[1] * J[18 * rv + i] + cl[2] * J[18 * ra + i];
  return cl[0] * g[rl] + cl[1] * g[rv] + cl[2] * g[ra];
}

static int add_grad(int64_t k, const double *grad, const double *w0, const double *w1,
                    const double *w2, const int64_t *cps, const int64_t *colof,
                    double scale, int64_t c0, int64_t W, double *row) {
  for (int i = 0; i < 4; ++i) {
    int64_t base = colof[cps[4 * k + i]];
    if (base < 0) continue;
    int64_t off = base - c0;
    if (off < 0 || off + 6 > W) return 1;
    double a = w0[4 * k + i] * scale, b = w1[4 * k + i] * scale, c = w2[4 * k + i] * scale;
    double *o = row + off;
    for (int d = 0; d < 6; ++d) o[d] += a * grad[d] + b * grad[6 + d] + c * grad[12 + d];
  }
  return 0;
}

int band_rows(int64_t nk, const int64_t *kk, const int64_t *cc,
              int64_t nj, const int64_t *jk, const int64_t *jside, const int64_t *jleg,
              int64_t n_knot, const double *g, const double *J,
              const double *w0, const double *w1, const double *w2, const int64_t *cps,
              const int64_t *colof, const double *gsc, const double *jc,
              const int64_t *ic, const int64_t *c0, int64_t W,
              double *vals, double *Ar) {
  memset(Ar, 0, sizeof(double) * (size_t)((nk + nj) * W));
  for (int64_t r = 0; r < nk; ++r) {
    int64_t k = kk[r], c = cc[r];
    double s = 1.0 / gsc[c];
    vals[r] = g[k * n_knot + c] * s;
    if (add_grad(k, J + 18 * (k * n_knot + c), w0, w1, w2, cps, colof, s, c0[r], W,
                 Ar + W * r))
      return 1;
  }
  for (int64_t q = 0; q < nj; ++q) {
    int64_t r = nk + q, leg = jleg[q];
    const double *cf = jc + 6 * jside[q];
    double val = 0.0;
    for (int t = 0; t < 2; ++t) {
      int64_t k = jk[q] + t;
      const double *cl = cf + 3 * t;
      double grad[18];
      val += jerk_part(k, leg, cl, n_knot, g, J, ic + 6 * jside[q] + 3 * t, grad);
      if (add_grad(k, grad, w0, w1, w2, cps, colof, 1.0, c0[r], W, Ar + W * r)) return 1;
    }
    vals[r] = val;
  }
  return 0;
}

#define MAX_COL 1024

/* row (n_col,) in x -> column `r` of AuT; returns row . x */
static double put_row(const double *row, int64_t n_col, const double *Rinv, const double *x,
                      int64_t n_x, double *AuT, int64_t ld, int64_t r) {
  double out[MAX_COL], jx = 0.0;
  for (int64_t j = 0; j < n_col; ++j) out[j] = 0.0;
  for (int64_t c = 0; c < n_col; ++c) {
    double v = row[c];
    if (v == 0.0) continue;
    if (c < n_x) jx += v * x[c];
    const double *Rc = Rinv + c * n_col;
    for (int64_t j = c; j < n_col; ++j) out[j] += v * Rc[j];
  }
  for (int64_t j = 0; j < n_col; ++j) AuT[j * ld + r] = out[j];
  return jx;
}

/* returns 0, or 1 if n_col exceeds MAX_COL (nothing written) */
int mpc_rows(int64_t nk, const int64_t *kk, const int64_t *cc,
             int64_t nj, const int64_t *jk, const int64_t *jside, const int64_t *jleg,
             int64_t n_knot, const double *g, const double *J,
             const double *w0, const double *w1, const double *w2, const int64_t *cps,
             const int64_t *colof, const double *gsc, const double *glo,
             const double *ghi, const double *jc, double jlim, const int64_t *ic,
             const double *x, int64_t n_x, int64_t n_col, const double *Rinv,
             int64_t ld, int64_t n_rows_max, double *AuT, double *lb, double *ub) {
  if (n_col > MAX_COL) return 1;
  double row[MAX_COL];
  for (int64_t r = 0; r < nk; ++r) {
    int64_t k = kk[r], c = cc[r];
    double s = 1.0 / gsc[c];
    memset(row, 0, sizeof(double) * (size_t)n_col);
    add_grad(k, J + 18 * (k * n_knot + c), w0, w1, w2, cps, colof, s, 0, n_col, row);
    double jx = put_row(row, n_col, Rinv, x, n_x, AuT, ld, r);
    double val = g[k * n_knot + c] * s;
    lb[r] = glo[c] * s - val + jx;
    ub[r] = ghi[c] * s - val + jx;
  }
  for (int64_t q = 0; q < nj; ++q) {
    int64_t r = nk + q, leg = jleg[q];
    const double *cf = jc + 6 * jside[q];
    double val = 0.0;
    memset(row, 0, sizeof(double) * (size_t)n_col);
    for (int t = 0; t < 2; ++t) {
      int64_t k = jk[q] + t;
      const double *cl = cf + 3 * t;
      double grad[18];
      val += jerk_part(k, leg, cl, n_knot, g, J, ic + 6 * jside[q] + 3 * t, grad);
      add_grad(k, grad, w0, w1, w2, cps, colof, 1.0, 0, n_col, row);
    }
    double jx = put_row(row, n_col, Rinv, x, n_x, AuT, ld, r);
    lb[r] = -jlim - val + jx;
    ub[r] = jlim - val + jx;
  }
  for (int64_t j = 0; j < n_col; ++j)
    for (int64_t r = nk + nj; r < n_rows_max; ++r) AuT[j * ld + r] = 0.0;
  return 0;
}

/* Every row's normalised violation (Transcription.all_row_values; 1 = at the bound),
 * flat: knot row (k, c) at k n_knot + c, jerk row (k, i) at K n_knot + k n_int + i.
 * Knot column c: mode 0 |g - a| b (two-sided: a the middle, b 1 / half width);
 * mode 1 (1 - g) b (one-sided, ideal value 1: b = 1 / (1 - lo)); mode 2: 0 (no guard);
 * mode 3 (g - a) b (a force row with one side's limit: b = 1 / that bound, signed).
 * Jerk column i: |jc[side] . (l, v, a)_k, (l, v, a)_k+1| / jmax of leg jleg[i]. */
void row_values(int64_t K, int64_t n_knot, const double *g, const int64_t *mode,
                const double *a, const double *b, int64_t n_int, const int64_t *jside,
                const int64_t *jleg, const double *jc, double inv_jmax,
                const int64_t *ic, double *out) {
  for (int64_t k = 0; k < K; ++k) {
    const double *gk = g + k * n_knot;
    double *o = out + k * n_knot;
    for (int64_t c = 0; c < n_knot; ++c) {
      double v = 0.0;
      if (mode[c] == 0) v = fabs(gk[c] - a[c]) * b[c];
      else if (mode[c] == 1) v = (1.0 - gk[c]) * b[c];
      else if (mode[c] == 3) v = (gk[c] - a[c]) * b[c];
      o[c] = v;
    }
  }
  double *oj = out + K * n_knot;
  for (int64_t k = 0; k + 1 < K; ++k) {
    const double *g0 = g + k * n_knot, *g1 = g0 + n_knot;
    for (int64_t i = 0; i < n_int; ++i) {
      const double *cf = jc + 6 * jside[i];
      const int64_t *c = ic + 6 * jside[i];
      int64_t l = jleg[i];
      double j = cf[0] * g0[c[0] + l] + cf[1] * g0[c[1] + l] + cf[2] * g0[c[2] + l]
               + cf[3] * g1[c[3] + l] + cf[4] * g1[c[4] + l] + cf[5] * g1[c[5] + l];
      oj[k * n_int + i] = fabs(j) * inv_jmax;
    }
  }
}
