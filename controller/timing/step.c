/* Path timing's per-step work (controller/timing/step.py holds its Python twin, PyStep, and
 * says what each part does; law.py the method). Compiled on first use against the MuJoCo
 * that Python loaded (controller/native.py), and called through ctypes: a call costs about 0.15 us
 * where the same dozen mju_* calls from Python cost 5 us, more than the rest of the step.
 *
 * It calls the same mju_* functions in the same order as PyStep, and its scalar arithmetic
 * is PyStep's expression for expression (compiled with -ffp-contract=off: no fused
 * multiply-adds), so that both give the same numbers bit for bit (tests/test_path_step.py).
 *
 * Layout must match step.py's _State field for field. */
#include <math.h>
#include <mujoco/mujoco.h>

typedef struct {
  /* the plan, bound once: rows of WIDTH doubles */
  const double *table, *slope, *plan_sd, *plan_feed;
  double *ref;              /* (25,) the interpolated row: p, conj(q), twist, q', q */
  const double *q;          /* (6,) the measured joint angles [rad] */
  const double *J;          /* (6, 6) the tool Jacobian, row-major */
  const double *v;          /* (6,) the law's commanded twist */
  double *qdot;             /* (6,) the solver's result, completed in place */
  double *qff, *qfb, *jq, *vfb;
  const double *e;          /* (6,) the law's pose error [m, rad] */
  const double *inv_v;      /* (6,) 1 / speed limit */
  const double *inv_da;     /* (6,) 1 / (acceleration limit * dt) */
  double *prev, *d;         /* (6,) the last command, the change */
  double *u_log, *sd_log;   /* (max_steps,) u and s_dot per step */
  double u, s_dot, ratio, u_end, kq, lag_p, lag_r, sd_min, dsd, v_ok, a_ok;
  long k, i, width;
  int guarded, accel, feed;
} State;

/* The reference at u: the table row interpolated, its twist scaled by s_dot. */
void rrc_reference(State *s) {
  s->i = (long)s->u;
  const long o = s->i * s->width;
  mju_addScl(s->ref, s->table + o, s->slope + o, s->u - (double)s->i, (int)s->width);
  if (s->s_dot != 1.0) mju_scl(s->ref + 7, s->ref + 7, s->s_dot, 6);
}

/* The feed-forward qff = q' s_dot + k_p (q(s) - q) and the twist left to the solver,
 * vfb = v - J qff; where nothing is fed forward, vfb = v. */
void rrc_feed(State *s) {
  s->feed = s->plan_feed[s->i] != 0.0;
  if (s->feed) {
    mju_sub(s->qfb, s->ref + 19, s->q, 6);
    mju_scl(s->qff, s->ref + 13, s->s_dot, 6);
    mju_addToScl(s->qff, s->qfb, s->kq, 6);
    mju_mulMatVec(s->jq, s->J, s->qff, 6, 6);
    mju_sub(s->vfb, s->v, s->jq, 6);
  } else {
    mju_copy(s->vfb, s->v, 6);
  }
}

static double max_abs_scaled(const double *x, const double *w) {
  double m = fabs(x[0] * w[0]);
  for (int j = 1; j < 6; j++) {
    const double a = fabs(x[j] * w[j]);
    if (a > m) m = a;
  }
  return m;
}

/* The total command within the speed limits (uniform scaling) and the change within the
 * acceleration limits (scaled, direction kept); the speed ratio divided by. */
static double guard(State *s) {
  double ratio = 1.0;
  if (!(mju_norm(s->qdot, 6) <= s->v_ok)) {
    const double m = max_abs_scaled(s->qdot, s->inv_v);
    ratio = m > 1.0 ? m : 1.0;
    if (ratio > 1.0) mju_scl(s->qdot, s->qdot, 1.0 / ratio, 6);
  }
  if (s->accel) {
    mju_sub(s->d, s->qdot, s->prev, 6);
    if (!(mju_norm(s->d, 6) <= s->a_ok)) {
      const double r = max_abs_scaled(s->d, s->inv_da);
      if (r > 1.0) {
        mju_scl(s->d, s->d, 1.0 / r, 6);
        mju_add(s->qdot, s->prev, s->d, 6);
      }
    }
  }
  mju_copy(s->prev, s->qdot, 6);
  return ratio;
}

/* After the solve: qdot += qff, the guard, the step's u and s_dot logged; then, unless the
 * path's end is reached (returns 1), the next s_dot and u. */
int rrc_finish(State *s) {
  if (s->feed) mju_addTo(s->qdot, s->qff, 6);
  if (s->guarded) s->ratio = guard(s);
  s->u_log[s->k] = s->u;
  s->sd_log[s->k] = s->s_dot;
  s->k += 1;
  if (s->u >= s->u_end) return 1;
  const long i = s->i;
  const double f = s->u - (double)i;
  double target = s->plan_sd[i] + f * (s->plan_sd[i + 1] - s->plan_sd[i]);
  if (s->feed) {
    const double lp = mju_norm(s->e, 3) * s->lag_p, lr = mju_norm(s->e + 3, 3) * s->lag_r;
    const double lag = lr > lp ? lr : lp;
    if (lag > 1.0) target /= lag;
    if (s->ratio > 1.0) {
      const double c = s->s_dot / s->ratio;
      if (c < target) target = c;
    }
  }
  if (s->sd_min > target) target = s->sd_min;
  double sd = s->s_dot - s->dsd;
  if (!(sd > target)) sd = target;  /* max(target, s_dot - dsd) */
  const double up = s->s_dot + s->dsd;
  if (up < sd) sd = up;
  if (1.0 < sd) sd = 1.0;
  s->s_dot = sd;
  const double u = s->u + sd;
  s->u = s->u_end < u ? s->u_end : u;
  return 0;
}
