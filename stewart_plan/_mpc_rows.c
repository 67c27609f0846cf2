/* The causal controller's QP rows, one pass (see RecedingHorizonMPC._rows_c).
 *
 * The MPC linearises its selected constraint rows at the warm start x every tick.  The
 * general path (Transcription.select, g_values, jacobian_triplets, a scatter into the
 * dense matrix, then A R^-1 by BLAS) is a few dozen numpy calls on a few hundred rows:
 * most of a tick's time, and a threaded BLAS call that stalls when the other core is busy.
 * Here the same arithmetic is one single-threaded loop.
 *
 * Knot row (k, c), scaled by 1/gsc[c]: value g[k, c]; gradient on free control point
 * cps[k, i], DOF d: w0[k, i] J[k, c, d] + w1[k, i] J[k, c, 6 + d] + w2[k, i] J[k, c, 12 + d].
 * Jerk row (k, side, leg): sum over the two knots t = k, k + 1 of c_l l + c_v v + c_a a
 * of that leg (c = jc[side], 6 coefficients, already divided by the jerk scale), and its
 * gradient the same combination of the three rows' gradients.
 *
 * colof: (ncp,) 6 x (index of the free control point), or -1 for a fixed one.
 * Rinv: (n_col, n_col) row-major, upper triangular: the rows go out as a = A R^-1 (the QP
 * in u = R x), written transposed: AuT[j * ld + row], rows n_rows .. n_rows_max - 1 zero.
 * lb, ub (n_rows,): the linearised bounds lo - g + A x, hi - g + A x (in x and u alike). */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAX_COL 1024

static void add_grad(int64_t k, const double *grad, const double *w0, const double *w1,
                     const double *w2, const int64_t *cps, const int64_t *colof,
                     double scale, double *row) {
  for (int i = 0; i < 4; ++i) {
    int64_t base = colof[cps[4 * k + i]];
    if (base < 0) continue;
    double a = w0[4 * k + i] * scale, b = w1[4 * k + i] * scale, c = w2[4 * k + i] * scale;
    for (int d = 0; d < 6; ++d)
      row[base + d] += a * grad[d] + b * grad[6 + d] + c * grad[12 + d];
  }
}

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
             const double *ghi, const double *jc, double jlim,
             int64_t Lc, int64_t Vc, int64_t Ac,
             const double *x, int64_t n_x, int64_t n_col, const double *Rinv,
             int64_t ld, int64_t n_rows_max, double *AuT, double *lb, double *ub) {
  if (n_col > MAX_COL) return 1;
  double row[MAX_COL];
  for (int64_t r = 0; r < nk; ++r) {
    int64_t k = kk[r], c = cc[r];
    double s = 1.0 / gsc[c];
    memset(row, 0, sizeof(double) * (size_t)n_col);
    add_grad(k, J + 18 * (k * n_knot + c), w0, w1, w2, cps, colof, s, row);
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
      int64_t rl = k * n_knot + Lc + leg, rv = k * n_knot + Vc + leg,
              ra = k * n_knot + Ac + leg;
      double grad[18];
      for (int i = 0; i < 18; ++i)
        grad[i] = cl[0] * J[18 * rl + i] + cl[1] * J[18 * rv + i] + cl[2] * J[18 * ra + i];
      val += cl[0] * g[rl] + cl[1] * g[rv] + cl[2] * g[ra];
      add_grad(k, grad, w0, w1, w2, cps, colof, 1.0, row);
    }
    double jx = put_row(row, n_col, Rinv, x, n_x, AuT, ld, r);
    lb[r] = -jlim - val + jx;
    ub[r] = jlim - val + jx;
  }
  for (int64_t j = 0; j < n_col; ++j)
    for (int64_t r = nk + nj; r < n_rows_max; ++r) AuT[j * ld + r] = 0.0;
  return 0;
}
