/* The planner's smooth singularity guard, knot by knot (see KnotModel.soft_conditioning):
 * with M = A'A, A = J_U with its rotation columns divided by r, normalised by tr(M)/6,
 *     c = (tr M^-4)^(-1/8) / (tr M^4)^(1/8),
 * tr M^4 = |M^2|_F^2 and tr M^-4 = |M^-2|_F^2 (M symmetric), M^-1 by Cholesky.
 * In numpy this was a dozen calls on (K, 6, 6) arrays, a third of a causal-controller
 * tick's kinematics; here it is one loop.  A non-finite J gives NaN (the planner treats
 * it as such); a J_U that is singular to working precision gives 0. */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* VW knots at once, one per vector lane: every lane does the same operations in the
   same order, with no multiply-add fused, so a knot's value does not depend on its
   neighbours or on the build (VW = 4 under AVX2, 2 without).  A lane that fails a test
   (non-finite, tr M <= 0, not positive definite) computes on and is replaced at the
   end.  One knot at a time, the sums' chains of additions were latency-bound: on 2,000
   knots that loop took more than the values of every row. */
#ifdef __AVX2__
#define VW 4
#else
#define VW 2
#endif
typedef double vd __attribute__((vector_size(8 * VW)));

static vd vfrob2_of_square(const vd S[36]) {
  vd t = {0};
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) {
      vd s = {0};
      for (int k = 0; k < 6; ++k) s += S[6 * i + k] * S[6 * k + j];
      t += (i == j ? 1.0 : 2.0) * s * s;
    }
  return t;
}

static void soft_conditioning_block(const double *J, double r, double *out) {
  double ir = 1.0 / r;
  vd A[36], M[36], L[36], Mi[36], il[6];
  int bad[VW] = {0};          /* 1: non-finite (NaN), 2: tr <= 0 or not SPD (0) */
  for (int i = 0; i < 36; ++i) {
    double f = (i % 6) >= 3 ? ir : 1.0;
    for (int l = 0; l < VW; ++l) {
      A[i][l] = J[36 * l + i] * f;
      if (!isfinite(A[i][l])) bad[l] = 1;
    }
  }
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j <= i; ++j) {
      vd s = {0};
      for (int q = 0; q < 6; ++q) s += A[6 * q + i] * A[6 * q + j];
      M[6 * i + j] = M[6 * j + i] = s;
    }
  vd tr = {0};
  for (int i = 0; i < 6; ++i) tr += M[7 * i];
  for (int l = 0; l < VW; ++l)
    if (!bad[l] && !(tr[l] > 0.0)) bad[l] = 2;
  vd iscale = 6.0 / tr;
  for (int i = 0; i < 36; ++i) M[i] *= iscale;
  for (int j = 0; j < 6; ++j) {
    vd d = M[7 * j];
    for (int q = 0; q < j; ++q) d -= L[6 * j + q] * L[6 * j + q];
    vd ljj;
    for (int l = 0; l < VW; ++l) {
      if (!bad[l] && !(d[l] > 1e-300)) bad[l] = 2;
      ljj[l] = bad[l] ? 1.0 : sqrt(d[l]);
    }
    L[7 * j] = ljj;
    il[j] = 1.0 / ljj;
    for (int i = j + 1; i < 6; ++i) {
      vd s = M[6 * i + j];
      for (int q = 0; q < j; ++q) s -= L[6 * i + q] * L[6 * j + q];
      L[6 * i + j] = s * il[j];
    }
  }
  for (int c = 0; c < 6; ++c) {
    vd y[6], x[6];
    for (int i = 0; i < 6; ++i) {
      vd s = {0};
      if (i == c) s += 1.0;
      for (int q = 0; q < i; ++q) s -= L[6 * i + q] * y[q];
      y[i] = s * il[i];
    }
    for (int i = 5; i >= 0; --i) {
      vd s = y[i];
      for (int q = i + 1; q < 6; ++q) s -= L[6 * q + i] * x[q];
      x[i] = s * il[i];
    }
    for (int i = 0; i < 6; ++i) Mi[6 * i + c] = x[i];
  }
  vd tp = vfrob2_of_square(M), ti = vfrob2_of_square(Mi);
  for (int l = 0; l < VW; ++l)
    out[l] = bad[l] == 1 ? NAN : bad[l] == 2 ? 0.0 : pow(ti[l] * tp[l], -1.0 / 8.0);
}

/* J: n blocks of 36 doubles, row-major (J[6 i + j] = d length_i / d pose_j); the last
   partial block is padded with copies of its first knot */
void soft_conditioning(int64_t n, const double *J, double r, double *out) {
  int64_t k = 0;
  for (; k + VW <= n; k += VW) soft_conditioning_block(J + 36 * k, r, out + k);
  if (k < n) {
    double Jp[36 * VW], op[VW];
    for (int l = 0; l < VW; ++l)
      memcpy(Jp + 36 * l, J + 36 * (k + (k + l < n ? l : 0)), sizeof(double) * 36);
    soft_conditioning_block(Jp, r, op);
    for (int64_t l = 0; k + l < n; ++l) out[k + l] = op[l];
  }
}
