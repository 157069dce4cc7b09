/* The paper's closed loop (Test 2), written from the generated header's documentation alone:
 * the comment above a4wd1_paper_rk4_step gives its inputs and outputs in order, their sizes and
 * meaning, and the work arrays' macros. Reads from stdin: the step h, the number of steps n, the
 * closed-loop state xi (8), the gains (8), the parameters p (9), then n rows of ref3 (18) and
 * eta3 (6); prints the state after the n steps. */
#include <stdio.h>
#include "a4wd1.h"

#define SYM a4wd1_paper_rk4_step

static int read(double *v, int n) {
    for (int i = 0; i < n; ++i)
        if (scanf("%lf", &v[i]) != 1) return 0;
    return 1;
}

int main(void) {
    double h, xi[8], xi_next[8], gains[8], p[9], ref3[18], eta3[6], tau[2], y[2];
    long n;
    if (scanf("%lf %ld", &h, &n) != 2 || !read(xi, 8) || !read(gains, 8) || !read(p, 9)) return 2;
    const casadi_real *arg[a4wd1_paper_rk4_step_SZ_ARG];
    casadi_real *res[a4wd1_paper_rk4_step_SZ_RES];
    casadi_int iw[a4wd1_paper_rk4_step_SZ_IW + 1];
    casadi_real w[a4wd1_paper_rk4_step_SZ_W + 1];
    /* in 0 xi, 1 ref3, 2 eta3, 3 gains, 4 p, 5 p_ctrl, 6 h; out 0 xi_next, 1 tau, 2 y */
    arg[0] = xi; arg[1] = ref3; arg[2] = eta3; arg[3] = gains; arg[4] = p; arg[5] = p; arg[6] = &h;
    res[0] = xi_next; res[1] = tau; res[2] = y;
    for (long k = 0; k < n; ++k) {
        if (!read(ref3, 18) || !read(eta3, 6)) return 2;
        if (SYM(arg, res, iw, w, 0)) return 1;
        for (int i = 0; i < 8; ++i) xi[i] = xi_next[i];
    }
    for (int i = 0; i < 8; ++i) printf("%.17g\n", xi[i]);
    return 0;
}
