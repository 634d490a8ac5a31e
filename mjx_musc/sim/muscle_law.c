// The muscle-unit law and low-level controller as a C MuJoCo control callback.
//
// The NumPy law of reference.py (NumpyLaw, _Loop.control_tick, _Loop.physics_inputs)
// operation by operation, in float64, for one simulation per call: mujoco.batch.Batch
// runs mj_step on its threads and MuJoCo calls musc_control after the position and
// velocity stages of every step (as mj_step1 -> law -> mj_step2 in reference_rollout),
// so a keyframe of 100 physics steps is one Batch.step(nstep=100) with no Python
// between steps. Compiled on first use by compiled_law.py; see docs/design.md §7.
//
// Which simulation a call is for: the last userdata slot holds its index into the
// context's (B, ...) arrays (load_body reserves it; the state row keeps it).
// The context is set for one rollout (musc_set_context) and cleared after it, so the
// callback does nothing for any other stepping (the renderer's mj_forward, say).

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include <mujoco/mujoco.h>

#define MUSC_ABI 3  // bump with any change to MuscContext (compiled_law.py checks it)

typedef struct {
  // sizes
  int nsim, n, nj, n_key, n_push, n_wobble, n_rec;
  int substeps, ticks_per_keyframe, soft_joint_limits, nuserdata;
  double dt, keyframe_dt, joint_limit_stiffness, joint_limit_damping;
  // static indices
  const int *tendon_ids, *ctrl_ids, *qpos_adr, *dof_adr, *rec_sites;  // (n) (n) (nj) (nj) (n_rec)
  int force_site, force_body, force_root;
  // law constants, (B, n) unless said
  const double *k1, *k2, *kd, *damping, *alpha, *max_step, *e_max;
  const double *stiffness, *f_bias, *f_max, *c_minus, *c_plus, *c_gain, *limiter_enabled;
  const double *joint_friction, *joint_friction_velocity;  // (B, nj)
  const double *tendon_friction, *tendon_friction_velocity, *sensor_noise_std, *sensor_bias;
  const double *force_scale;  // (B)
  const double *joint_lo, *joint_hi;  // (nj)
  // scenario
  const double *commands;  // (B, T, n)
  const double *push_start, *push_duration;  // (B, K)
  const double *push_mean;  // (B, K, 3)
  const double *wobble_amplitude;  // (B, K, M, 3)
  const double *wobble_frequency;  // (B, K, M)
  const double *wobble_phase;  // (B, K, M, 3)
  const double *push_max;  // (B)
  const double *hand_target;  // (B, T, 3)
  const double *hand_stiffness, *hand_damping, *hand_max, *hand_start, *hand_stop;  // (B)
  // load-cell noise N(0, 1) of ticks noise_first ... noise_first + noise_count - 1
  const double *noise;  // (noise_count, B, n)
  int64_t noise_first, noise_count;
  // controller state, read and written: (B, n), step counter (B)
  double *l, *delta_l_e, *tension, *target;
  int64_t *step;
  // observations of each simulation's last step: (B, n) (B, nj) (B, nj) (B, n) (B, n)
  // (B, n_rec, 3) (B, 3); error (B): nonzero where a call found bad input
  double *obs_tension, *obs_theta, *obs_qvel, *obs_length, *obs_l, *obs_site_pos, *obs_ext;
  int *error;
} MuscContext;

static const MuscContext* ctx = NULL;

int musc_abi(void) { return MUSC_ABI; }

int musc_context_size(void) { return (int)sizeof(MuscContext); }

void musc_set_context(const MuscContext* c) { ctx = c; }

static inline double clampd(double x, double lo, double hi) {
  return x < lo ? lo : (x > hi ? hi : x);
}

// mjx_musc.sim.human.clip_norm of a 3-vector
static inline void clip_norm3(double v[3], double max_norm) {
  double nrm = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + 1e-12);
  double s = fmin(1.0, max_norm / nrm);
  v[0] *= s; v[1] *= s; v[2] *= s;
}

// mjx_musc.sim.muscle.elastic_tension of muscle i of simulation row r (index r*n + i)
static inline double elastic_tension(const MuscContext* c, size_t ri, double e) {
  double ep = e > 0.0 ? e : 0.0;
  double cc_ = 1.0 / c->kd[ri];
  double a = c->k2[ri] * cc_ * cc_;
  double b = 1.0 + c->k1[ri] * cc_ + 2.0 * c->k2[ri] * cc_ * ep;
  double q = c->k1[ri] * ep + c->k2[ri] * ep * ep;
  double disc = b * b - 4.0 * a * q;
  if (disc < 0.0) disc = 0.0;
  return 2.0 * q / (b + sqrt(disc));
}

// The low-level controller of control tick `tick` (reference._Loop.control_tick).
static void control_tick(const MuscContext* c, int b, int64_t tick) {
  const int n = c->n, tpk = c->ticks_per_keyframe;
  const int64_t k = tick / tpk;
  const double w = (double)(tick % tpk + 1) / tpk;
  const double* now = c->commands + ((size_t)b * c->n_key + k) * n;
  const double* prev = c->commands + ((size_t)b * c->n_key + (k > 0 ? k - 1 : 0)) * n;
  const double* z = c->noise + ((size_t)(tick - c->noise_first) * c->nsim + b) * n;
  for (int i = 0; i < n; i++) {
    size_t ri = (size_t)b * n + i;
    double f = c->tension[ri] + c->sensor_bias[ri] + c->sensor_noise_std[ri] * z[i];
    double l_cmd = prev[i] + w * (now[i] - prev[i]);
    double dle = c->delta_l_e[ri];
    double dist = fabs(f - c->f_max[ri]);
    double up = dle + fmin(c->c_gain[ri] * dist - dle, c->c_plus[ri] * dist);
    double down = dle + fmax(-dle, -c->c_minus[ri] * dist);
    dle = (f > c->f_max[ri] ? up : down) * c->limiter_enabled[ri];
    c->delta_l_e[ri] = dle;
    c->target[ri] = l_cmd + dle + (f - c->f_bias[ri]) / c->stiffness[ri];
  }
}

// The simulated human's force at the force site (human.push_force + human.hand_force).
static void external_force(const MuscContext* c, const mjModel* m, const mjData* d, int b,
                           double t, double out[3]) {
  const int K = c->n_push, M = c->n_wobble;
  double f[3] = {0.0, 0.0, 0.0};
  for (int k = 0; k < K; k++) {
    size_t bk = (size_t)b * K + k;
    double tau = t - c->push_start[bk], dur = c->push_duration[bk];
    if (!(tau >= 0.0 && tau <= dur)) continue;
    double s = sin(M_PI * tau / dur);
    double env = s * s;
    for (int x = 0; x < 3; x++) {
      double wob = 0.0;
      for (int j = 0; j < M; j++) {
        size_t bkj = bk * M + j;
        double arg = 2.0 * M_PI * c->wobble_frequency[bkj] * tau + c->wobble_phase[bkj * 3 + x];
        wob += c->wobble_amplitude[bkj * 3 + x] * sin(arg);
      }
      f[x] += env * (c->push_mean[bk * 3 + x] + wob);
    }
  }
  clip_norm3(f, c->push_max[b]);
  if (t >= c->hand_start[b] && t < c->hand_stop[b]) {
    const double* pos = d->site_xpos + 3 * c->force_site;
    const double* cvel = d->cvel + 6 * c->force_body;
    const double* com = d->subtree_com + 3 * c->force_root;
    double off[3] = {pos[0] - com[0], pos[1] - com[1], pos[2] - com[2]};
    double vel[3] = {cvel[3] - (off[1] * cvel[2] - off[2] * cvel[1]),
                     cvel[4] - (off[2] * cvel[0] - off[0] * cvel[2]),
                     cvel[5] - (off[0] * cvel[1] - off[1] * cvel[0])};
    double s = t / c->keyframe_dt - 1.0;
    double kf = clampd(floor(s), 0.0, (double)(c->n_key - 1));
    int k0 = (int)kf, k1 = k0 + 1 < c->n_key ? k0 + 1 : c->n_key - 1;
    double w = clampd(s - kf, 0.0, 1.0);
    const double* g0 = c->hand_target + ((size_t)b * c->n_key + k0) * 3;
    const double* g1 = c->hand_target + ((size_t)b * c->n_key + k1) * 3;
    double h[3];
    for (int x = 0; x < 3; x++) {
      double goal = g0[x] + w * (g1[x] - g0[x]);
      h[x] = c->hand_stiffness[b] * (goal - pos[x]) - c->hand_damping[b] * vel[x];
    }
    clip_norm3(h, c->hand_max[b]);
    for (int x = 0; x < 3; x++) f[x] += h[x];
  }
  for (int x = 0; x < 3; x++) out[x] = c->force_scale[b] * f[x];
}

// mjcb_control: one physics step's muscle units and applied forces
// (reference._Loop.physics_inputs), after the control tick when one falls on this step.
void musc_control(const mjModel* m, mjData* d) {
  const MuscContext* c = ctx;
  if (!c || m->nuserdata != c->nuserdata) return;
  double idx = d->userdata[m->nuserdata - 1];
  int b = (int)idx;
  if (!(idx >= 0.0) || b >= c->nsim || (double)b != idx) return;
  const int n = c->n, nj = c->nj;
  const int64_t s = c->step[b];
  if (s % c->substeps == 0) {
    int64_t tick = s / c->substeps;
    if (tick < c->noise_first || tick >= c->noise_first + c->noise_count) {
      c->error[b] = 1;  // no noise drawn for this tick: the driver's bug, reported
      return;
    }
    control_tick(c, b, tick);
  }
  const double t = (double)s * c->dt;  // as simulate.rollout: step index × dt
  for (int i = 0; i < n; i++) {
    size_t ri = (size_t)b * n + i;
    int tid = c->tendon_ids[i];
    double length = d->ten_length[tid], rate = d->ten_velocity[tid];
    double l = c->l[ri];
    double l_new = l + clampd(c->alpha[ri] * (c->target[ri] - l), -c->max_step[ri],
                              c->max_step[ri]);
    if (l_new < length - c->e_max[ri]) l_new = length - c->e_max[ri];
    double l_rate = (l_new - l) / c->dt;
    double e = length - l_new, e_rate = rate - l_rate;
    double f = 0.0;
    if (e > 0.0) {
      f = elastic_tension(c, ri, e) + c->damping[ri] * e_rate;
      if (f < 0.0) f = 0.0;
    }
    double friction = c->tendon_friction[ri] * tanh(rate / c->tendon_friction_velocity[ri]);
    d->ctrl[c->ctrl_ids[i]] = -(f + friction);
    c->l[ri] = l_new;
    c->tension[ri] = f;
    c->obs_tension[ri] = f;
    c->obs_length[ri] = length;
    c->obs_l[ri] = l_new;
  }
  for (int j = 0; j < nj; j++) {
    size_t rj = (size_t)b * nj + j;
    double q = d->qpos[c->qpos_adr[j]], qd = d->qvel[c->dof_adr[j]];
    double tau = -c->joint_friction[rj] * tanh(qd / c->joint_friction_velocity[rj]);
    if (c->soft_joint_limits) {
      int over = q > c->joint_hi[j], under = q < c->joint_lo[j];
      tau = tau + (over ? -c->joint_limit_stiffness * (q - c->joint_hi[j]) : 0.0)
            + (under ? c->joint_limit_stiffness * (c->joint_lo[j] - q) : 0.0)
            - ((over || under) ? c->joint_limit_damping * qd : 0.0);
    }
    d->qfrc_applied[c->dof_adr[j]] = tau;
    c->obs_theta[rj] = q;
    c->obs_qvel[rj] = qd;
  }
  double ext[3];
  external_force(c, m, d, b, t, ext);
  const double* pos = d->site_xpos + 3 * c->force_site;
  const double* xi = d->xipos + 3 * c->force_body;
  double r[3] = {pos[0] - xi[0], pos[1] - xi[1], pos[2] - xi[2]};
  double* wrench = d->xfrc_applied + 6 * c->force_body;
  wrench[0] = ext[0]; wrench[1] = ext[1]; wrench[2] = ext[2];
  wrench[3] = r[1] * ext[2] - r[2] * ext[1];
  wrench[4] = r[2] * ext[0] - r[0] * ext[2];
  wrench[5] = r[0] * ext[1] - r[1] * ext[0];
  for (int x = 0; x < 3; x++) c->obs_ext[(size_t)b * 3 + x] = ext[x];
  for (int k = 0; k < c->n_rec; k++)
    for (int x = 0; x < 3; x++)
      c->obs_site_pos[((size_t)b * c->n_rec + k) * 3 + x] = d->site_xpos[3 * c->rec_sites[k] + x];
  c->step[b] = s + 1;
}
