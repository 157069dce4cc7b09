/* The model behind every FMU of a4wd1-codegen, whatever the FMI version: the variables, the
 * right-hand side and the outputs from the generated functions (CasADi's calling convention
 * f(arg, res, iw, w, mem)), and the fixed-step RK4 of co-simulation.
 *
 * config.h, written by a4wd1_codegen.fmu for each FMU, defines:
 *   NX, NU, NP, NY      states, inputs, parameters, outputs
 *   CLOSED_LOOP         0: forward dynamics with inputs tau; 1: the paper's closed loop
 *   NQ                  the coordinates the output function reads (the first NQ states)
 *   NP_ROBOT            closed loop: the robot's parameters (then 8 gains, then 6 of the ellipse)
 *   STIFF               1: co-simulation checks the step against the fastest mode at rest
 *   RK4_LIMIT           h |lambda| above this is outside RK4's stability interval
 *   F_RHS, F_OUT, F_STEP  generated functions: forward_dynamics or closed_loop, output, rk4_step
 *   F_GRIP              (optional) gripper_pose, whose first three entries are outputs 3 to 5
 *   START_V             start values of all variables, in value-reference order
 *   MODEL_NAME          the model's name in messages
 *
 * Value references: 0 time, then the states, their derivatives, the inputs, the parameters,
 * the outputs and the co-simulation step fixed_step, one after the other.
 */
#ifndef A4WD1_FMU_MODEL_H
#define A4WD1_FMU_MODEL_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "config.h"

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

#define VR_TIME 0
#define VR_X 1
#define VR_DX (VR_X + NX)
#define VR_U (VR_DX + NX)
#define VR_P (VR_U + NU)
#define VR_Y (VR_P + NP)
#define VR_H (VR_Y + NY)
#define NV (VR_H + 1)

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define DECLARE_GENERATED(f)                                                                    \
    int f(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem); \
    int CAT(f, _work)(casadi_int * sz_arg, casadi_int * sz_res, casadi_int * sz_iw, casadi_int * sz_w);
DECLARE_GENERATED(F_RHS)
DECLARE_GENERATED(F_OUT)
#if CLOSED_LOOP
DECLARE_GENERATED(F_STEP)
#endif
#ifdef F_GRIP
DECLARE_GENERATED(F_GRIP)
#endif

static const double start_values[NV] = START_V;

typedef struct {
    double v[NV];        /* every variable by value reference */
    int fresh;           /* derivatives and outputs are those of v's time, states, inputs, parameters */
    int initialized;     /* after exit from initialization mode */
    int checked_step;    /* the step was checked against the current parameters */
    double lambda;       /* the fastest mode found by the last check [1/s] */
    const casadi_real** arg;
    casadi_real** res;
    casadi_int* iw;
    casadi_real* w;
    char message[512];   /* the last error, for the version's logger */
} Model;

static void work_max(casadi_int* a, casadi_int* r, casadi_int* i, casadi_int* w,
                     int (*work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*)) {
    casadi_int a1, r1, i1, w1;
    work(&a1, &r1, &i1, &w1);
    if (a1 > *a) *a = a1;
    if (r1 > *r) *r = r1;
    if (i1 > *i) *i = i1;
    if (w1 > *w) *w = w1;
}

static Model* model_new(void) {
    Model* m = (Model*)calloc(1, sizeof(Model));
    casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    if (!m) return NULL;
    work_max(&sz_arg, &sz_res, &sz_iw, &sz_w, CAT(F_RHS, _work));
    work_max(&sz_arg, &sz_res, &sz_iw, &sz_w, CAT(F_OUT, _work));
#if CLOSED_LOOP
    work_max(&sz_arg, &sz_res, &sz_iw, &sz_w, CAT(F_STEP, _work));
#endif
#ifdef F_GRIP
    work_max(&sz_arg, &sz_res, &sz_iw, &sz_w, CAT(F_GRIP, _work));
#endif
    m->arg = (const casadi_real**)calloc((size_t)sz_arg + 1, sizeof(casadi_real*));
    m->res = (casadi_real**)calloc((size_t)sz_res + 1, sizeof(casadi_real*));
    m->iw = (casadi_int*)calloc((size_t)sz_iw + 1, sizeof(casadi_int));
    m->w = (casadi_real*)calloc((size_t)sz_w + 1, sizeof(casadi_real));
    if (!m->arg || !m->res || !m->iw || !m->w) {
        free(m->arg); free(m->res); free(m->iw); free(m->w); free(m);
        return NULL;
    }
    memcpy(m->v, start_values, sizeof(m->v));
    return m;
}

static void model_free(Model* m) {
    if (!m) return;
    free(m->arg); free(m->res); free(m->iw); free(m->w);
    free(m);
}

static void model_reset(Model* m) {
    memcpy(m->v, start_values, sizeof(m->v));
    m->fresh = 0;
    m->initialized = 0;
    m->checked_step = 0;
}

#if CLOSED_LOOP
/* The reference [x_d, y_d, dx_d, dy_d, ddx_d, ddy_d] on the ellipse at time t. */
static void ellipse(const double* e, double t, double* ref) {
    const double a = e[0], b = e[1], period = e[2], xc = e[3], yc = e[4], phase = e[5];
    const double w = 2.0 * 3.14159265358979323846 / period, ph = w * t + phase;
    const double c = cos(ph), s = sin(ph);
    ref[0] = xc + a * c;
    ref[1] = yc + b * s;
    ref[2] = -a * w * s;
    ref[3] = b * w * c;
    ref[4] = -a * w * w * c;
    ref[5] = -b * w * w * s;
}
#endif

/* xdot = f(t, x) at the model's inputs and parameters (and tau, for the closed loop's outputs). */
static int rhs(Model* m, double t, const double* x, double* xdot, double* tau) {
#if CLOSED_LOOP
    double ref[6], eta[2] = {0.0, 0.0}, tau_[2];
    const double* p = m->v + VR_P;
    ellipse(p + NP_ROBOT + 8, t, ref);
    m->arg[0] = x; m->arg[1] = ref; m->arg[2] = eta; m->arg[3] = p + NP_ROBOT; m->arg[4] = p; m->arg[5] = p;
    m->res[0] = xdot; m->res[1] = tau ? tau : tau_;
#else
    (void)t; (void)tau;
    m->arg[0] = x; m->arg[1] = m->v + VR_U; m->arg[2] = m->v + VR_P;
    m->res[0] = xdot;
#endif
    return F_RHS(m->arg, m->res, m->iw, m->w, 0);
}

/* Derivatives and outputs at the current time, states, inputs and parameters. */
static int model_update(Model* m) {
    double y[2];
    double* out = m->v + VR_Y;
    if (m->fresh) return 0;
#if CLOSED_LOOP
    {
        double ref[6];
        if (rhs(m, m->v[VR_TIME], m->v + VR_X, m->v + VR_DX, out + 4)) return 1;
        ellipse(m->v + VR_P + NP_ROBOT + 8, m->v[VR_TIME], ref);
        m->arg[0] = m->v + VR_X; m->arg[1] = m->v + VR_P; m->res[0] = y;
        if (F_OUT(m->arg, m->res, m->iw, m->w, 0)) return 1;
        out[0] = y[0]; out[1] = y[1];
        out[2] = y[0] - ref[0]; out[3] = y[1] - ref[1];
    }
#else
    if (rhs(m, m->v[VR_TIME], m->v + VR_X, m->v + VR_DX, NULL)) return 1;
    m->arg[0] = m->v + VR_X; m->arg[1] = m->v + VR_P; m->res[0] = y;
    if (F_OUT(m->arg, m->res, m->iw, m->w, 0)) return 1;
    out[0] = y[0]; out[1] = y[1];
#ifdef F_GRIP
    {
        double pose[4];  /* the gripper's tool point [x, y, z] and pitch */
        m->arg[0] = m->v + VR_X; m->arg[1] = m->v + VR_P; m->res[0] = pose;
        if (F_GRIP(m->arg, m->res, m->iw, m->w, 0)) return 1;
        out[2] = pose[0]; out[3] = pose[1]; out[4] = pose[2];
    }
#endif
#endif
    m->fresh = 1;
    return 0;
}

/* |lambda|_max of d xdot / d x at rest (zero states and inputs) at the current parameters:
 * central differences give the Jacobian, and Gelfand's formula rho(J) = lim ||J^k||^(1/k)
 * with k = 2^20 (twenty squarings, each rescaled) gives its spectral radius from above. */
static double fastest_mode(Model* m) {
    double J[NX * NX], A[NX * NX], B[NX * NX], x[NX], fp[NX], fm[NX], u[NU > 0 ? NU : 1];
    double log_scale = 0.0, norm;
    int i, j, k, s;
    memcpy(u, m->v + VR_U, sizeof(double) * NU);
    memset(m->v + VR_U, 0, sizeof(double) * NU);
    for (j = 0; j < NX; j++) {
        const double d = 1e-7;
        memset(x, 0, sizeof(x));
        x[j] = d;
        rhs(m, 0.0, x, fp, NULL);
        x[j] = -d;
        rhs(m, 0.0, x, fm, NULL);
        for (i = 0; i < NX; i++) J[i * NX + j] = (fp[i] - fm[i]) / (2.0 * d);
    }
    memcpy(m->v + VR_U, u, sizeof(double) * NU);
    memcpy(A, J, sizeof(A));
    for (s = 0; s < 20; s++) {
        norm = 0.0;
        for (i = 0; i < NX * NX; i++) norm = fmax(norm, fabs(A[i]));
        if (!(norm > 0.0) || !isfinite(norm)) return norm > 0.0 ? INFINITY : 0.0;
        for (i = 0; i < NX * NX; i++) A[i] /= norm;
        log_scale = 2.0 * (log_scale + log(norm));  /* A_s = J^(2^s) / exp(log_scale_s) after squaring */
        for (i = 0; i < NX; i++)
            for (j = 0; j < NX; j++) {
                double acc = 0.0;
                for (k = 0; k < NX; k++) acc += A[i * NX + k] * A[k * NX + j];
                B[i * NX + j] = acc;
            }
        memcpy(A, B, sizeof(A));
    }
    norm = 0.0;  /* the infinity norm of J^(2^20) / exp(log_scale) */
    for (i = 0; i < NX; i++) {
        double row = 0.0;
        for (j = 0; j < NX; j++) row += fabs(A[i * NX + j]);
        norm = fmax(norm, row);
    }
    if (!(norm > 0.0)) return 0.0;
    return exp((log_scale + log(norm)) / 1048576.0);
}

/* 0 if the co-simulation step is usable; else 1 with the reason in m->message. */
static int check_step(Model* m) {
    const double h = m->v[VR_H];
    if (!(h > 0.0) || !isfinite(h)) {
        snprintf(m->message, sizeof(m->message), "fixed_step = %g s: must be finite and > 0", h);
        return 1;
    }
#if STIFF
    if (!m->checked_step) {
        m->lambda = fastest_mode(m);
        m->checked_step = 1;
    }
    if (h * m->lambda > RK4_LIMIT) {
        snprintf(m->message, sizeof(m->message),
                 "fixed_step = %g s is too large for RK4 on the %s model: its friction's fastest mode is "
                 "%.4g 1/s, so RK4 needs fixed_step < %.3g s (default %g s)",
                 h, MODEL_NAME, m->lambda, RK4_LIMIT / m->lambda, start_values[VR_H]);
        return 1;
    }
#endif
    return 0;
}

/* One RK4 step of length h from the current time and states. */
static int rk4(Model* m, double h) {
    double* x = m->v + VR_X;
    const double t = m->v[VR_TIME];
#if CLOSED_LOOP
    /* the generated rk4_step, with the reference at t, t + h/2 and t + h */
    double ref3[18], eta3[6] = {0, 0, 0, 0, 0, 0}, xn[NX], tau[2], y[2];
    const double* p = m->v + VR_P;
    ellipse(p + NP_ROBOT + 8, t, ref3);
    ellipse(p + NP_ROBOT + 8, t + 0.5 * h, ref3 + 6);
    ellipse(p + NP_ROBOT + 8, t + h, ref3 + 12);
    m->arg[0] = x; m->arg[1] = ref3; m->arg[2] = eta3; m->arg[3] = p + NP_ROBOT; m->arg[4] = p; m->arg[5] = p;
    m->arg[6] = &h;
    m->res[0] = xn; m->res[1] = tau; m->res[2] = y;
    if (F_STEP(m->arg, m->res, m->iw, m->w, 0)) return 1;
    memcpy(x, xn, sizeof(xn));
#else
    double k1[NX], k2[NX], k3[NX], k4[NX], xs[NX];
    int i;
    if (rhs(m, t, x, k1, NULL)) return 1;
    for (i = 0; i < NX; i++) xs[i] = x[i] + 0.5 * h * k1[i];
    if (rhs(m, t + 0.5 * h, xs, k2, NULL)) return 1;
    for (i = 0; i < NX; i++) xs[i] = x[i] + 0.5 * h * k2[i];
    if (rhs(m, t + 0.5 * h, xs, k3, NULL)) return 1;
    for (i = 0; i < NX; i++) xs[i] = x[i] + h * k3[i];
    if (rhs(m, t + h, xs, k4, NULL)) return 1;
    for (i = 0; i < NX; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
#endif
    m->fresh = 0;
    return 0;
}

/* Advance from t0 by H: ceil(H / fixed_step) equal RK4 steps, none longer than fixed_step. */
static int model_do_step(Model* m, double t0, double H) {
    long n, i;
    double hs;
    if (!(H > 0.0) || !isfinite(H)) {
        snprintf(m->message, sizeof(m->message), "communication step = %g s: must be finite and > 0", H);
        return 1;
    }
    if (check_step(m)) return 1;
    n = (long)ceil(H / m->v[VR_H] - 1e-9);
    if (n < 1) n = 1;
    hs = H / (double)n;
    for (i = 0; i < n; i++) {
        m->v[VR_TIME] = t0 + (double)i * hs;
        if (rk4(m, hs)) {
            snprintf(m->message, sizeof(m->message), "the generated step failed at t = %g s", m->v[VR_TIME]);
            return 1;
        }
    }
    m->v[VR_TIME] = t0 + H;
    m->fresh = 0;
    for (i = 0; i < NX; i++)
        if (!isfinite(m->v[VR_X + i])) {
            snprintf(m->message, sizeof(m->message),
                     "the state became non-finite by t = %g s; use a smaller fixed_step", t0 + H);
            return 1;
        }
    return 0;
}

/* Set one variable; 1 with the reason in m->message if it may not be set. */
static int model_set(Model* m, unsigned vr, double value) {
    if (vr >= NV || vr == VR_TIME || (vr >= VR_DX && vr < VR_U) || (vr >= VR_Y && vr < VR_H)) {
        snprintf(m->message, sizeof(m->message), "value reference %u: not a variable that can be set", vr);
        return 1;
    }
    if (vr == VR_H && m->initialized) {
        snprintf(m->message, sizeof(m->message), "fixed_step: fixed, set it before initialization ends");
        return 1;
    }
    if (!isfinite(value)) {
        snprintf(m->message, sizeof(m->message), "value reference %u = %g: must be finite", vr, value);
        return 1;
    }
    if (vr >= VR_P && vr < VR_Y) m->checked_step = 0;
    m->v[vr] = value;
    m->fresh = 0;
    return 0;
}

/* Get one variable; 1 with the reason in m->message if there is none. */
static int model_get(Model* m, unsigned vr, double* value) {
    if (vr >= NV) {
        snprintf(m->message, sizeof(m->message), "value reference %u: no such variable", vr);
        return 1;
    }
    if (((vr >= VR_DX && vr < VR_U) || (vr >= VR_Y && vr < VR_H)) && model_update(m)) {
        snprintf(m->message, sizeof(m->message), "the generated model failed at t = %g s", m->v[VR_TIME]);
        return 1;
    }
    *value = m->v[vr];
    return 0;
}

#endif
