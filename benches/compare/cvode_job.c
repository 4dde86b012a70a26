/* The comparison job in C with SUNDIALS CVODE: BDF, Newton iteration, dense linear solver with
 * the analytic Jacobian, CVodeSetStopTime at every section time tau = kT (exact stops, no
 * interpolation). docs/model.md's explicit dimensionless system with the dead-zone mesh; the
 * coefficients come from compare.py (one file), so both harnesses integrate the same system.
 *
 * Usage: cvode_job COEFFS RTOL ATOL K0 NPER REPEATS
 * COEFFS: kappa[5] two_zeta[5] couple[5] weight[5] g_total two_zeta_m b omega f1m
 *         k_cos[5] k_sin[5] ne e_cos[ne] e_sin[ne] x0[12]   (whitespace separated)
 * Integrates from x0 at tau = K0 T for NPER periods (best wall time of REPEATS runs) and prints
 * "time_s T steps N rhs N jac N lu N rejected N", then the section points k = K0..K0+NPER.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_types.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

typedef struct {
  double kappa[5], two_zeta[5], couple[5], weight[5];
  double g_total, two_zeta_m, b, omega, f1m;
  double k_cos[5], k_sin[5];
  int ne;
  double e_cos[8], e_sin[8];
} Model;

static void excitation(const Model *m, double t, double *kap, double *force) {
  double s1 = sin(m->omega * t), c1 = cos(m->omega * t);
  double c = c1, s = s1, k = 1.0, f = m->f1m;
  int n = m->ne > 5 ? m->ne : 5;
  for (int i = 0; i < n; i++) {
    if (i < 5) k += m->k_cos[i] * c - m->k_sin[i] * s;
    if (i < m->ne) f += m->e_cos[i] * c - m->e_sin[i] * s;
    double cn = c * c1 - s * s1;
    s = s * c1 + c * s1;
    c = cn;
  }
  *kap = k;
  *force = f;
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *user) {
  const Model *m = (const Model *)user;
  const double *x = N_VGetArrayPointer(y);
  double *dx = N_VGetArrayPointer(ydot);
  double kap, force;
  excitation(m, t, &kap, &force);
  double lam = x[5], g = 0.0;
  if (lam > m->b) g = lam - m->b;
  else if (lam < -m->b) g = lam + m->b;
  double mesh = m->two_zeta_m * x[11] + kap * g;
  double acc = force - m->g_total * mesh;
  for (int s = 0; s < 5; s++) {
    double spring = m->two_zeta[s] * x[6 + s] + m->kappa[s] * x[s];
    dx[s] = x[6 + s];
    dx[6 + s] = -spring - m->couple[s] * mesh;
    acc -= m->weight[s] * spring;
  }
  dx[5] = x[11];
  dx[11] = acc;
  return 0;
}

static int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *user, N_Vector t1,
               N_Vector t2, N_Vector t3) {
  (void)fy; (void)t1; (void)t2; (void)t3;
  const Model *m = (const Model *)user;
  const double *x = N_VGetArrayPointer(y);
  double kap, force;
  excitation(m, t, &kap, &force);
  double dg = fabs(x[5]) > m->b ? 1.0 : 0.0;
  double g_lam = kap * dg, g_dlam = m->two_zeta_m;
  SUNMatZero(J);
  for (int s = 0; s < 5; s++) {
    SM_ELEMENT_D(J, s, 6 + s) = 1.0;
    SM_ELEMENT_D(J, 6 + s, s) = -m->kappa[s];
    SM_ELEMENT_D(J, 6 + s, 6 + s) = -m->two_zeta[s];
    SM_ELEMENT_D(J, 6 + s, 5) = -m->couple[s] * g_lam;
    SM_ELEMENT_D(J, 6 + s, 11) = -m->couple[s] * g_dlam;
    SM_ELEMENT_D(J, 11, s) = -m->weight[s] * m->kappa[s];
    SM_ELEMENT_D(J, 11, 6 + s) = -m->weight[s] * m->two_zeta[s];
  }
  SM_ELEMENT_D(J, 5, 11) = 1.0;
  SM_ELEMENT_D(J, 11, 5) = -m->g_total * g_lam;
  SM_ELEMENT_D(J, 11, 11) = -m->g_total * g_dlam;
  return 0;
}

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#define READ(v) if (fscanf(f, "%lf", &(v)) != 1) { fprintf(stderr, "bad coefficient file\n"); return 2; }

int main(int argc, char **argv) {
  if (argc < 7) {
    fprintf(stderr, "usage: cvode_job COEFFS RTOL ATOL K0 NPER REPEATS\n");
    return 2;
  }
  Model m;
  double x0[12];
  FILE *f = fopen(argv[1], "r");
  if (!f) { perror(argv[1]); return 2; }
  for (int i = 0; i < 5; i++) READ(m.kappa[i]);
  for (int i = 0; i < 5; i++) READ(m.two_zeta[i]);
  for (int i = 0; i < 5; i++) READ(m.couple[i]);
  for (int i = 0; i < 5; i++) READ(m.weight[i]);
  READ(m.g_total); READ(m.two_zeta_m); READ(m.b); READ(m.omega); READ(m.f1m);
  for (int i = 0; i < 5; i++) READ(m.k_cos[i]);
  for (int i = 0; i < 5; i++) READ(m.k_sin[i]);
  double ne; READ(ne); m.ne = (int)ne;
  if (m.ne < 0 || m.ne > 8) { fprintf(stderr, "ne out of range\n"); return 2; }
  for (int i = 0; i < m.ne; i++) READ(m.e_cos[i]);
  for (int i = 0; i < m.ne; i++) READ(m.e_sin[i]);
  for (int i = 0; i < 12; i++) READ(x0[i]);
  fclose(f);
  double rtol = atof(argv[2]), atol = atof(argv[3]);
  int k0 = atoi(argv[4]), nper = atoi(argv[5]), repeats = atoi(argv[6]);
  if (repeats < 1) repeats = 1;
  double period = 2.0 * M_PI / m.omega;

  SUNContext ctx;
  if (SUNContext_Create(NULL, &ctx)) return 1;
  double *pts = malloc(sizeof(double) * 12 * (nper + 1));
  double best = INFINITY;
  long nst = 0, nfe = 0, nje = 0, nsetups = 0, netf = 0, ncfn = 0;
  for (int r = 0; r < repeats; r++) {
    double t_start = now();
    N_Vector y = N_VNew_Serial(12, ctx);
    for (int i = 0; i < 12; i++) NV_Ith_S(y, i) = x0[i];
    void *mem = CVodeCreate(CV_BDF, ctx);
    double t = k0 * period;
    CVodeInit(mem, rhs, t, y);
    CVodeSStolerances(mem, rtol, atol);
    CVodeSetUserData(mem, &m);
    SUNMatrix A = SUNDenseMatrix(12, 12, ctx);
    SUNLinearSolver LS = SUNLinSol_Dense(y, A, ctx);
    CVodeSetLinearSolver(mem, LS, A);
    CVodeSetJacFn(mem, jac);
    CVodeSetMaxNumSteps(mem, 10000000);
    for (int i = 0; i < 12; i++) pts[i] = x0[i];
    for (int k = 1; k <= nper; k++) {
      double tk = (k0 + k) * period;
      CVodeSetStopTime(mem, tk);
      double tret;
      int flag = CVode(mem, tk, y, &tret, CV_NORMAL);
      if (flag < 0) { fprintf(stderr, "CVode failed (%d) at k = %d\n", flag, k); return 1; }
      for (int i = 0; i < 12; i++) pts[12 * k + i] = NV_Ith_S(y, i);
    }
    double dt = now() - t_start;
    if (dt < best) best = dt;
    CVodeGetNumSteps(mem, &nst);
    CVodeGetNumRhsEvals(mem, &nfe);
    CVodeGetNumJacEvals(mem, &nje);
    CVodeGetNumLinSolvSetups(mem, &nsetups);
    CVodeGetNumErrTestFails(mem, &netf);
    CVodeGetNumNonlinSolvConvFails(mem, &ncfn);
    SUNLinSolFree(LS);
    SUNMatDestroy(A);
    N_VDestroy(y);
    CVodeFree(&mem);
  }
  printf("time_s %.6e steps %ld rhs %ld jac %ld lu %ld rejected %ld\n", best, nst, nfe, nje, nsetups,
         netf + ncfn);
  for (int k = 0; k <= nper; k++) {
    for (int i = 0; i < 12; i++) printf(i ? " %.17e" : "%.17e", pts[12 * k + i]);
    printf("\n");
  }
  free(pts);
  SUNContext_Free(&ctx);
  return 0;
}
