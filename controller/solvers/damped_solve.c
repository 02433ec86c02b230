/* The damped solve of dls.py's DampedSolve, out = J^T (J J^T + lam2 I)^-1 v, in one call:
 * the same mju_* functions in the same order as its Python twin (five pybind calls at about
 * 0.5 us each, more than the arithmetic), so the numbers are the same bit for bit.
 * Compiled on first use by controller/native.py. Returns 0 when the Cholesky factorisation
 * meets a pivot below pivot_min (the caller then solves by least squares).
 * Arrays must match dls.py's _Bound: J (6, 6) row-major, v (6,), out (6,), A (6, 6), y (6,). */
#include <mujoco/mujoco.h>

typedef struct {
  const double *J, *v;
  double *out, *A, *y;
  double pivot_min;
} Bound;

int rrc_damped_solve(const Bound *b, double lam2) {
  double *A = b->A;
  mju_mulMatMatT(A, b->J, b->J, 6, 6, 6);
  for (int i = 0; i < 6; i++) A[7 * i] += lam2;
  if (mju_cholFactor(A, 6, b->pivot_min) != 6) return 0;
  mju_cholSolve(b->y, A, b->v, 6);
  mju_mulMatTVec(b->out, b->J, b->y, 6, 6);
  return 1;
}
