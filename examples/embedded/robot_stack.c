/*
 * The robot's stack in C99 (robot_stack.h): what runs on the A4WD1's board every 10 ms, on its
 * sensors only, the same computation as the Python stack
 *
 *   make_stack("skid_steer", sensors=SensorSpec.preset("encoders+gyro+pose30"))   (src/a4wd1_codegen/stack.py)
 *
 * with the gains of Test 2, one sample of computation delay, the estimator's default history (0.5 s).
 * It uses only the generated C of the skid_steer model (generated/c/skid_steer/a4wd1.c) and libm:
 * no CasADi runtime, no heap, no work arrays (*_SZ_W = 0).
 *
 * Each stack_step(t, counts, gyro, fix, ref) does what Stack.step does:
 *
 *   1. the estimator (src/a4wd1_codegen/estimator.py): z = [(counts + 1/2) 2 pi / cpr, gyro];
 *      ekf_predict to t, ekf_update on z; the sample joins the history (a ring of STACK_RING
 *      slots: each sample's time, z, its fixes and the estimate after it; the slot before the
 *      oldest holds the estimate the oldest starts from); samples older than STACK_HISTORY leave.
 *      A pose fix taken at fix_time goes into the first sample at or after fix_time (after the
 *      fixes already there with the same time), and the history is replayed from that sample:
 *      from the previous estimate, ekf_predict to each fix's time and ekf_update_pose, then
 *      ekf_predict to the sample's time and ekf_update. A fix older than the history is dropped.
 *   2. the estimate in the skid-steer layout (ekf_skid_state, the wheel angles from the counts),
 *      predicted over the delay: the pose along its rates (the velocity turned by the heading's
 *      rate), the reference along its rate and acceleration;
 *   3. control_init on the first sample; control_volts (the controller, the torque-speed envelope
 *      as its limit, the motor inverse): V, s_dot; s += dt s_dot;
 *   4. the command returned one sample late.
 *
 * Where it differs from the Python stack by construction: the history holds at most
 * STACK_HISTORY_SAMPLES samples (if samples came faster than STACK_DT, the oldest leave early) and a
 * sample at most STACK_FIXES_PER_SAMPLE fixes (more are dropped); neither happens at 100 Hz with
 * fixes at 30 Hz. The nominal parameters are compiled in (`robot_stack params` prints them;
 * tests/runtime/test_embedded_stack.py checks them against the Python presets).
 *
 * The program replays a log of the sensors' readings through the stack:
 *   stdin (CSV, a header line allowed), one row per sample:
 *     t,enc_R,enc_L,gyro,has_fix,fix_x,fix_y,fix_theta,fix_time,ref_x,ref_y,ref_dx,ref_dy,ref_ddx,ref_ddy
 *     (a4wd1_codegen.studies.robot.write_measurements writes it from a run of the Python stack)
 *   stdout (CSV), one row per sample: t,V_R,V_L, then the estimate (10) after the sample
 *   stderr: the time of one stack_step (the median over all steps of all passes, the median of those
 *     with a fix, whose replay makes them the longest, and of those without; the 95th percentile,
 *     the worst) and the fixes dropped in the last pass; then the time of each generated function
 *     a step calls, each called 2000 times in a row on the last estimate.
 * Usage: robot_stack x_G y_G theta [passes=1] < meas.csv > volts.csv   (pose0; passes: replays of the
 *        log for timing, the stack reset before each; the output is the first pass's)
 *        robot_stack params                                              (the compiled-in parameters)
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "a4wd1.h"
#include "robot_stack.h"

#if a4wd1_skid_steer_ekf_predict_SZ_W > 0 || a4wd1_skid_steer_ekf_update_SZ_W > 0 || \
    a4wd1_skid_steer_ekf_update_pose_SZ_W > 0 || a4wd1_skid_steer_ekf_skid_state_SZ_W > 0 || \
    a4wd1_skid_steer_control_volts_SZ_W > 0 || a4wd1_skid_steer_control_init_SZ_W > 0
#error "the generated functions need work arrays: size them from the *_SZ_W macros"
#endif

#define PI 3.14159265358979323846
#define NE 14 /* the estimator's state: x_G, y_G, theta, u, omega, a_u, a_omega, x0, alpha, s_d, rho, b_g, phi_R,
                 phi_L */
#define IX0 7 /* where x0, alpha, rho and phi_R (phi_L after it) are in it */
#define IALPHA 8
#define IRHO 10
#define IPHI 12
#define NP (NE * NE)
#define NS 7 /* the controller's state */
#define DELAY 1
/* two times closer than this are the same instant [s] (estimator.TIME_TOLERANCE) */
#define TOL 1e-9
/* the encoders' counts per wheel revolution (the preset's encoder_cpr) */
#define CPR 12000.0
/* one count [rad] */
#define COUNT (2 * PI / CPR)

/* --- the stack's nominal parameters (the Python presets; `robot_stack params` prints them) ----- */
/* the model: SkidSteerParams.paper() [r, L, f_G, d, m_c, m_w, m_m, I_c, I_w, a, I_wz, mu, v_s, h_c, c_rr, slope, slope_dir] */
static const casadi_real P_MODEL[17] = {0.06, 0.34, 0.12, 0.02, 0.575, 0.332, 0.595, 0.00041500000000000006,
                                        0.0006609000000000001, 0.095, 0.0003984, 0.6, 0.003, 0.06, 0.0, 0.0, 0.0};
/* EstimatorNoise.for_sensors(SensorSpec.preset("encoders+gyro+pose30"), 0.01, "mujoco"):
   [q_u, q_omega, q_a, q_eps, q_x0, q_alpha, q_sd, q_rho, q_slip_mean, q_slip_diff, q_bias, r_enc, r_gyro, r_xy,
   r_theta] */
static const casadi_real NOISE[15] = {0.0005, 0.05, 0.1, 0.5, 0.002, 0.03, 0.005, 0.0002, 0.0005, 0.0005, 3e-06,
                                      0.00015114994701951814, 0.0008860806202983312, 0.002, 0.008726646259971648};
/* robot_controller_params(DriveParams.a4wd1()): the model, then tau_max (the drive's stall torque),
   dphi_max (0.8 of the no-load speed), k_u, k_omega, ki_u, ki_omega, k_x0 */
static const casadi_real P_CTRL[24] = {0.06, 0.34, 0.12, 0.02, 0.575, 0.332, 0.595, 0.00041500000000000006,
                                       0.0006609000000000001, 0.095, 0.0003984, 0.6, 0.003, 0.06, 0.0, 0.0, 0.0, 2.1854819999999995,
                                       16.755160819145566, 20.0, 20.0, 60.0, 60.0, 2.0};
/* the paper's Test 2 gains [k_p1, k_p2, k_d1, k_d2, k_i1, k_i2, gamma1, gamma2] */
static const casadi_real GAINS[8] = {6.0, 6.0, 3.0, 3.0, 2.0, 2.0, 3.0, 3.0};
/* DriveParams.a4wd1() [R, k_t, k_e, n, eta, J_m, V_bat, I_max] */
static const casadi_real P_DRIVE[8] = {6.291969955890626, 0.01909859317102744, 0.019098593171027443, 30.0, 0.7,
                                       1e-06, 12.0, 12.0};
/* Estimator.reset's prior: the standard deviations of the pose (m, m, rad), the body velocity, the
   accelerations, x0, alpha, s_d, rho, the gyro bias (the sensors' turn-on bias), the wheel angles (r_enc);
   x0 at the axle nearer the mass centre (+a: the mass centre is ahead of G in the preset) */
static const double PRIOR_SIGMA[NE] = {0.01, 0.01, 0.01, 0.01, 0.01, 0.5, 2.0, 0.01, 0.05, 0.02, 0.02,
                                       0.0017453292519943296, 0.00015114994701951814, 0.00015114994701951814};
#define PRIOR_X0 0.095
/* a standard deviation below this is raised to it (estimator.NOISE_FLOOR) */
#define NOISE_FLOOR 1e-6

/* --- the state, all static --------------------------------------------------------------------- */
typedef struct {
  double t;                                 /* the sample's time [s] */
  double z[3];                              /* its wheel angles and gyro */
  int nfix;                                 /* its fixes, by time */
  double fix_t[STACK_FIXES_PER_SAMPLE];
  double fix_z[STACK_FIXES_PER_SAMPLE][3];
  double x[NE];                             /* the estimate after it */
  double P[NP];                             /* (column-major; symmetric) */
} sample_t;

static struct {
  int started;       /* a sample has been processed since reset */
  double prior_x[NE];
  double t;          /* the last sample's time */
  double phi[2];     /* its wheel angles from the counts */
  sample_t ring[STACK_RING];
  int head, n;       /* the oldest sample's slot, the samples held; slot head - 1 is where the oldest starts */
  int have_s;
  double s[NS];      /* the controller's state */
  double pending[2]; /* the command computed at the last sample */
  double xs[10];     /* the last estimate, skid-steer layout */
  long dropped;
  int replayed;
} S;

static double scratch_x[2][NE], scratch_P[2][NP];

static int slot(int j) { return (S.head + j) % STACK_RING; }

/* --- the generated functions ------------------------------------------------------------------- */
static void predict(const double *x, const double *P, double h, double *xn, double *Pn) {
  const casadi_real *arg[5] = {x, P, &h, P_MODEL, NOISE};
  casadi_real *res[3] = {xn, Pn, 0};
  a4wd1_skid_steer_ekf_predict(arg, res, 0, 0, 0);
}

static void fuse_odometry(const double *x, const double *P, const double z[3], double *xn, double *Pn) {
  const casadi_real *arg[5] = {x, P, z, P_MODEL, NOISE};
  casadi_real *res[6] = {xn, Pn, 0, 0, 0, 0};
  a4wd1_skid_steer_ekf_update(arg, res, 0, 0, 0);
}

static void fuse_pose(const double *x, const double *P, const double z[3], double *xn, double *Pn) {
  const casadi_real *arg[5] = {x, P, z, P_MODEL, NOISE};
  casadi_real *res[6] = {xn, Pn, 0, 0, 0, 0};
  a4wd1_skid_steer_ekf_update_pose(arg, res, 0, 0, 0);
}

/* --- the estimator ------------------------------------------------------------------------------ */
/* Sample j of the history from the estimate before it: each fix at its time, then the prediction to
   the sample's time and the encoders and gyro (Estimator._run). */
static void run_sample(int j) {
  sample_t *s = &S.ring[slot(j)];
  const sample_t *start = &S.ring[(slot(j) + STACK_RING - 1) % STACK_RING];
  double tc = start->t;
  const double *x = start->x, *P = start->P;
  int k = 0; /* the scratch pair written next */
  for (int i = 0; i < s->nfix; i++) {
    if (s->fix_t[i] - tc > TOL) {
      predict(x, P, s->fix_t[i] - tc, scratch_x[k], scratch_P[k]);
      x = scratch_x[k], P = scratch_P[k], k ^= 1;
      tc = s->fix_t[i];
    }
    fuse_pose(x, P, s->fix_z[i], scratch_x[k], scratch_P[k]);
    x = scratch_x[k], P = scratch_P[k], k ^= 1;
  }
  if (s->t - tc > TOL) {
    predict(x, P, s->t - tc, scratch_x[k], scratch_P[k]);
    x = scratch_x[k], P = scratch_P[k];
  }
  fuse_odometry(x, P, s->z, s->x, s->P);
}

/* The fix taken at tf into the sample it belongs to, and the history replayed from there to the
   newest sample (Estimator._fix); 0 if the fix is dropped. */
static int insert_fix(double tf, const double zp[3]) {
  if (tf < S.ring[(S.head + STACK_RING - 1) % STACK_RING].t - TOL) { /* before the oldest sample starts */
    S.dropped++;
    return 0;
  }
  int j = 0;
  while (S.ring[slot(j)].t < tf - TOL) j++; /* tf <= t: the newest sample at the latest */
  sample_t *s = &S.ring[slot(j)];
  if (s->nfix == STACK_FIXES_PER_SAMPLE) {
    S.dropped++;
    return 0;
  }
  int at = s->nfix;
  while (at > 0 && s->fix_t[at - 1] > tf) at--; /* after the fixes of the same time: a stable sort */
  for (int i = s->nfix; i > at; i--) {
    s->fix_t[i] = s->fix_t[i - 1];
    memcpy(s->fix_z[i], s->fix_z[i - 1], sizeof s->fix_z[i]);
  }
  s->fix_t[at] = tf;
  memcpy(s->fix_z[at], zp, sizeof s->fix_z[at]);
  s->nfix++;
  for (int i = j; i < S.n; i++) run_sample(i);
  S.replayed = S.n - j;
  return 1;
}

static int all_finite(const double *v, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* Estimator.update: this sample into the history, then the fix. Estimator.update runs the new
   sample, then the replay for the fix runs it again from where the fix goes: here a fix that is
   applied skips the first run, whose result the replay would overwrite (which samples leave the
   history, and whether a fix is dropped, depend on the times only). */
static void estimator_update(double t, const double z[3], int has_fix, double tf, const double zp[3]) {
  if (!S.started) { /* the first sample: the prior at its time, the wheel angles at its counts */
    S.head = 1;
    S.n = 0;
    sample_t *p = &S.ring[0];
    p->t = t;
    memcpy(p->x, S.prior_x, sizeof p->x);
    p->x[IPHI] = z[0], p->x[IPHI + 1] = z[1];
    memset(p->P, 0, sizeof p->P);
    for (int i = 0; i < NE; i++) {
      const double sd = PRIOR_SIGMA[i] > NOISE_FLOOR ? PRIOR_SIGMA[i] : NOISE_FLOOR;
      p->P[i * NE + i] = sd * sd;
    }
    S.started = 1;
  }
  if (S.n == STACK_RING - 1) { /* full (samples faster than STACK_DT): the oldest leaves early */
    S.head = (S.head + 1) % STACK_RING;
    S.n--;
  }
  sample_t *s = &S.ring[slot(S.n)];
  s->t = t;
  memcpy(s->z, z, sizeof s->z);
  s->nfix = 0;
  S.n++;
  while (S.ring[S.head].t < t - STACK_HISTORY - TOL) { /* the oldest becomes where the next oldest starts */
    S.head = (S.head + 1) % STACK_RING;
    S.n--;
  }
  S.t = t;
  if (!(has_fix && insert_fix(tf, zp))) {
    run_sample(S.n - 1);
    S.replayed = 1;
  }
}

/* --- the stack ---------------------------------------------------------------------------------- */
void stack_reset(const double pose0[3]) {
  memset(&S, 0, sizeof S);
  for (int i = 0; i < 3; i++) S.prior_x[i] = pose0[i];
  S.prior_x[IX0] = PRIOR_X0;
  S.prior_x[IALPHA] = 1.0;
  S.prior_x[IRHO] = 1.0;
}

void stack_estimate(double x[10]) { memcpy(x, S.xs, sizeof S.xs); }

long stack_dropped(void) { return S.dropped; }

int stack_replayed(void) { return S.replayed; }

/* The estimate and the reference h seconds on (Stack._predicted). */
static void predicted(const double x[10], const double ref[6], double h, double xp[10], double rp[6]) {
  memcpy(xp, x, 10 * sizeof x[0]);
  memcpy(rp, ref, 6 * sizeof ref[0]);
  if (h == 0.0) return;
  const double th = x[2], w = x[7];
  const double c = cos(w * h / 2), s = sin(w * h / 2); /* the velocity turns with the heading: midpoint */
  xp[0] += h * (c * x[5] - s * x[6]);
  xp[1] += h * (s * x[5] + c * x[6]);
  xp[2] = th + h * w;
  const double cr = cos(w * h), sr = sin(w * h);
  xp[5] = cr * x[5] + -sr * x[6];
  xp[6] = sr * x[5] + cr * x[6];
  xp[3] = x[3] + h * x[8];
  xp[4] = x[4] + h * x[9];
  for (int i = 0; i < 2; i++) {
    rp[i] = ref[i] + h * ref[2 + i] + 0.5 * h * h * ref[4 + i];
    rp[2 + i] = ref[2 + i] + h * ref[4 + i];
  }
}

int stack_step(double t, const int32_t counts[2], double gyro, int has_fix, const double fix[3], double fix_time,
               const double ref[6], double volts[2]) {
  if (!isfinite(t) || (S.started && !(t > S.t))) return STACK_ERR_TIME;
  if (!isfinite(gyro) || !all_finite(ref, 6) || (has_fix && (!all_finite(fix, 3) || !isfinite(fix_time))))
    return STACK_ERR_INPUT;
  if (has_fix && fix_time > t + TOL) return STACK_ERR_FIX_TIME;
  const double z[3] = {((double)counts[0] + 0.5) * COUNT, ((double)counts[1] + 0.5) * COUNT, gyro};
  estimator_update(t, z, has_fix, fix_time, fix);
  const sample_t *last = &S.ring[slot(S.n - 1)];
  if (!all_finite(last->x, NE) || !all_finite(last->P, NP)) return STACK_ERR_NONFINITE;
  S.phi[0] = z[0], S.phi[1] = z[1];
  {
    const casadi_real *arg[3] = {last->x, S.phi, P_MODEL};
    casadi_real *res[1] = {S.xs};
    a4wd1_skid_steer_ekf_skid_state(arg, res, 0, 0, 0);
  }
  double xc[10], rc[6], v[2], sdot[NS];
  predicted(S.xs, ref, DELAY * STACK_DT, xc, rc);
  if (!S.have_s) {
    const casadi_real *arg[2] = {xc, P_CTRL};
    casadi_real *res[1] = {S.s};
    a4wd1_skid_steer_control_init(arg, res, 0, 0, 0);
    S.have_s = 1;
  }
  {
    const casadi_real *arg[6] = {xc, S.s, rc, GAINS, P_CTRL, P_DRIVE};
    casadi_real *res[3] = {v, sdot, 0};
    a4wd1_skid_steer_control_volts(arg, res, 0, 0, 0);
  }
  if (!all_finite(v, 2) || !all_finite(sdot, NS)) return STACK_ERR_NONFINITE;
  for (int i = 0; i < NS; i++) S.s[i] = S.s[i] + STACK_DT * sdot[i];
#if DELAY == 0
  volts[0] = v[0], volts[1] = v[1];
#else
  volts[0] = S.pending[0], volts[1] = S.pending[1];
  S.pending[0] = v[0], S.pending[1] = v[1];
#endif
  return STACK_OK;
}

#ifndef ROBOT_STACK_NO_MAIN
/* --- the program: a log of readings through the stack ---------------------------------------------- */
#define COLS 15
#define MAX_ROWS 100000
#define MAX_TIMES 400000

static double rows[MAX_ROWS][COLS];
static double times[MAX_TIMES], fix_times[MAX_TIMES], plain_times[MAX_TIMES];

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int by_value(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, long n) {
  if (n == 0) return NAN;
  qsort(v, (size_t)n, sizeof v[0], by_value);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* The time of each generated function a step calls, each called `reps` times in a row on the last
   estimate: what a step is made of. */
static void time_parts(long reps, const double ref[6]) {
  const sample_t *last = &S.ring[slot(S.n - 1)];
  double xn[NE], Pn[NP], xs[10], xc[10], rc[6], v[2], sdot[NS], spent[5];
  const double z_pose[3] = {last->x[0], last->x[1], last->x[2]};
  for (int f = 0; f < 5; f++) {
    const double t0 = now();
    for (long k = 0; k < reps; k++) {
      if (f == 0) predict(last->x, last->P, STACK_DT, xn, Pn);
      if (f == 1) fuse_odometry(last->x, last->P, last->z, xn, Pn);
      if (f == 2) fuse_pose(last->x, last->P, z_pose, xn, Pn);
      if (f == 3) {
        const casadi_real *arg[3] = {last->x, S.phi, P_MODEL};
        casadi_real *res[1] = {xs};
        a4wd1_skid_steer_ekf_skid_state(arg, res, 0, 0, 0);
      }
      if (f == 4) {
        predicted(S.xs, ref, DELAY * STACK_DT, xc, rc);
        const casadi_real *arg[6] = {xc, S.s, rc, GAINS, P_CTRL, P_DRIVE};
        casadi_real *res[3] = {v, sdot, 0};
        a4wd1_skid_steer_control_volts(arg, res, 0, 0, 0);
      }
    }
    spent[f] = (now() - t0) / (double)reps;
  }
  fprintf(stderr,
          "generated functions (each called %ld times on the last estimate): ekf_predict %.0f ns, ekf_update %.0f ns, "
          "ekf_update_pose %.0f ns, ekf_skid_state %.0f ns, control_volts (with the prediction over the delay) %.0f ns\n",
          reps, 1e9 * spent[0], 1e9 * spent[1], 1e9 * spent[2], 1e9 * spent[3], 1e9 * spent[4]);
}

static void print_vector(const char *name, const double *v, int n) {
  printf("%s", name);
  for (int i = 0; i < n; i++) printf(" %.17g", v[i]);
  printf("\n");
}

static void print_params(void) {
  const double zero[3] = {0, 0, 0};
  double sd[NE];
  print_vector("p", P_MODEL, (int)(sizeof P_MODEL / sizeof P_MODEL[0]));
  print_vector("noise", NOISE, (int)(sizeof NOISE / sizeof NOISE[0]));
  print_vector("p_ctrl", P_CTRL, (int)(sizeof P_CTRL / sizeof P_CTRL[0]));
  print_vector("gains", GAINS, (int)(sizeof GAINS / sizeof GAINS[0]));
  print_vector("pd", P_DRIVE, (int)(sizeof P_DRIVE / sizeof P_DRIVE[0]));
  stack_reset(zero);
  print_vector("prior_x", S.prior_x, NE);
  for (int i = 0; i < NE; i++) sd[i] = PRIOR_SIGMA[i] > NOISE_FLOOR ? PRIOR_SIGMA[i] : NOISE_FLOOR;
  for (int i = 0; i < NE; i++) sd[i] *= sd[i];
  print_vector("prior_P_diag", sd, NE);
  printf("dt %.17g\nhistory %.17g\ncpr %.17g\ndelay %d\nring %d\n", STACK_DT, STACK_HISTORY, CPR, DELAY, STACK_RING);
}

/* one CSV row of COLS numbers; 0 at a header or a blank line, -1 at a malformed row */
static int parse_row(const char *line, double out[COLS]) {
  const char *p = line;
  while (*p == ' ' || *p == '\t') p++;
  if (*p == '\0' || *p == '\n' || *p == '\r' || (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z')) return 0;
  for (int i = 0; i < COLS; i++) {
    char *end;
    out[i] = strtod(p, &end);
    if (end == p) return -1;
    p = end;
    while (*p == ' ') p++;
    if (i < COLS - 1) {
      if (*p != ',') return -1;
      p++;
    }
  }
  return 1;
}

int main(int argc, char **argv) {
  if (argc == 2 && strcmp(argv[1], "params") == 0) {
    print_params();
    return 0;
  }
  if (argc < 4 || argc > 5) {
    fprintf(stderr, "usage: robot_stack x_G y_G theta [passes=1] < meas.csv > volts.csv | robot_stack params\n");
    return 2;
  }
  const double pose0[3] = {atof(argv[1]), atof(argv[2]), atof(argv[3])};
  const long passes = argc > 4 ? atol(argv[4]) : 1;
  if (passes < 1) {
    fprintf(stderr, "robot_stack: passes = %s: expected an integer >= 1\n", argv[4]);
    return 2;
  }
  static char line[4096];
  long n = 0, lineno = 0;
  while (fgets(line, sizeof line, stdin)) {
    lineno++;
    if (n == MAX_ROWS) {
      fprintf(stderr, "robot_stack: more than %d rows\n", MAX_ROWS);
      return 2;
    }
    const int got = parse_row(line, rows[n]);
    if (got < 0) {
      fprintf(stderr, "robot_stack: line %ld: expected %d numbers separated by commas\n", lineno, COLS);
      return 2;
    }
    n += got;
  }
  long nt = 0, nf = 0, np = 0, fixes = 0;
  double worst = 0.0;
  printf("t,V_R,V_L,x_G,y_G,theta,phi_R,phi_L,dx_G,dy_G,dtheta,dphi_R,dphi_L\n");
  for (long pass = 0; pass < passes; pass++) {
    stack_reset(pose0);
    for (long k = 0; k < n; k++) {
      const double *r = rows[k];
      const int32_t counts[2] = {(int32_t)r[1], (int32_t)r[2]};
      const int has_fix = r[4] != 0.0;
      double volts[2];
      const double t0 = now();
      const int rc = stack_step(r[0], counts, r[3], has_fix, r + 5, r[8], r + 9, volts);
      const double spent = now() - t0;
      if (rc != STACK_OK) {
        fprintf(stderr, "robot_stack: row %ld (t = %g s): stack_step returned %d\n", k + 1, r[0], rc);
        return 1;
      }
      if (nt < MAX_TIMES) {
        times[nt++] = spent;
        if (has_fix) fix_times[nf++] = spent;
        else plain_times[np++] = spent;
      }
      worst = spent > worst ? spent : worst;
      if (pass == 0) {
        double x[10];
        stack_estimate(x);
        fixes += has_fix;
        printf("%.17g,%.17g,%.17g", r[0], volts[0], volts[1]);
        for (int i = 0; i < 10; i++) printf(",%.17g", x[i]);
        printf("\n");
      }
    }
  }
  const double med = median(times, nt); /* sorts times */
  const double p95 = nt ? times[(long)(0.95 * (double)(nt - 1) + 0.5)] : NAN;
  fprintf(stderr,
          "stack step: %.0f ns median over %ld steps (%ld passes of %ld samples, %ld with a late fix); "
          "with a fix (replay): %.0f ns median; without: %.0f ns median; 95th percentile %.0f ns, worst %.0f ns; "
          "%ld fixes dropped (static memory: %lu bytes of state)\n",
          1e9 * med, nt, passes, n, fixes, 1e9 * median(fix_times, nf), 1e9 * median(plain_times, np), 1e9 * p95,
          1e9 * worst, stack_dropped(), (unsigned long)(sizeof S + sizeof scratch_x + sizeof scratch_P));
  if (n > 0) time_parts(2000, rows[n - 1] + 9);
  return 0;
}
#endif
